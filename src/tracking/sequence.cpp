#include "jointlimits/tracking/sequence.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include <nlohmann/json.hpp>

#include "../core/json_reader.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/core/parallel.hpp"
#include "jointlimits/io/atomic_file.hpp"
#include "jointlimits/io/number_text.hpp"
#include "jointlimits/rotation/euler.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::tracking {
namespace {

using nlohmann::json;
using Eigen::Vector3d;

constexpr std::size_t kMaxFrames = std::size_t{1} << 22;
constexpr double kDegrees = 180.0 / std::numbers::pi;

// The dimensions as name/value pairs (one list for writing and reading).
std::vector<std::pair<const char*, double*>> dimension_fields(kinematics::UpperBodyDimensions& d) {
  return {{"shoulder_width", &d.shoulder_width}, {"shoulder_height", &d.shoulder_height}, {"shoulder_depth", &d.shoulder_depth},
          {"upper_arm", &d.upper_arm},           {"forearm", &d.forearm},                 {"hand", &d.hand},
          {"neck_height", &d.neck_height},       {"neck_depth", &d.neck_depth},           {"head_height", &d.head_height},
          {"head_depth", &d.head_depth},         {"pelvis_height", &d.pelvis_height},     {"pelvis_depth", &d.pelvis_depth},
          {"hip_width", &d.hip_width}};
}

json vec_json(const Eigen::Ref<const Eigen::VectorXd>& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json pose_json(const kinematics::Body& body, const kinematics::BodyPose& pose) {
  json joints = json::object();
  for (int j = 0; j < body.size(); ++j) {
    const kinematics::JointSpec& spec = body.joint(j);
    const kinematics::JointState& s = pose.joints[static_cast<std::size_t>(j)];
    switch (spec.type) {
      case kinematics::JointType::kFree:
      case kinematics::JointType::kBall: joints[spec.name] = vec_json(rotation::to_wxyz(s.rotation)); break;
      case kinematics::JointType::kEuler2: joints[spec.name] = vec_json(s.angles); break;
      case kinematics::JointType::kHinge: joints[spec.name] = vec_json(s.angles.head<1>()); break;
      case kinematics::JointType::kFixed: break;
    }
  }
  return {{"root_translation", vec_json(pose.root_translation)}, {"joints", joints}};
}

class TruthReader : public core::JsonReader {
 public:
  using JsonReader::JsonReader;

  Eigen::VectorXd vector(const json& j, const std::string& path, std::size_t n) const {
    const json& a = array(j, path, n);
    if (a.size() != n) fail(path, "expected " + std::to_string(n) + " numbers, found " + std::to_string(a.size()));
    Eigen::VectorXd v(static_cast<Eigen::Index>(n));
    for (std::size_t i = 0; i < n; ++i) v[static_cast<Eigen::Index>(i)] = number(a[i], path + "/" + std::to_string(i));
    return v;
  }

  kinematics::BodyPose pose(const json& j, const std::string& path, const kinematics::Body& body) const {
    kinematics::BodyPose p = body.neutral_pose();
    p.root_translation = vector(member(j, path, "root_translation"), path + "/root_translation", 3);
    const std::string jp = path + "/joints";
    const json& joints = member(j, path, "joints");
    for (int k = 0; k < body.size(); ++k) {
      const kinematics::JointSpec& spec = body.joint(k);
      kinematics::JointState& s = p.joints[static_cast<std::size_t>(k)];
      const std::string q = jp + "/" + spec.name;
      switch (spec.type) {
        case kinematics::JointType::kFree:
        case kinematics::JointType::kBall: {
          const Eigen::VectorXd w = vector(member(joints, jp, spec.name.c_str()), q, 4);
          if (w.norm() < 1e-6) fail(q, "a zero quaternion");
          s.rotation = rotation::from_wxyz(w[0], w[1], w[2], w[3]).normalized();
          break;
        }
        case kinematics::JointType::kEuler2: s.angles = vector(member(joints, jp, spec.name.c_str()), q, 2); break;
        case kinematics::JointType::kHinge: s.angles[0] = vector(member(joints, jp, spec.name.c_str()), q, 1)[0]; break;
        case kinematics::JointType::kFixed: break;
      }
    }
    return p;
  }
};

}  // namespace

SequenceTruth sequence_truth(const SubjectMotion& subject, const std::vector<std::int64_t>& indices,
                             const std::vector<std::int64_t>& frames, std::string source) {
  if (indices.size() != frames.size()) throw InvalidInputError("sequence truth: as many frame numbers as indices needed");
  SequenceTruth t;
  t.source = std::move(source);
  t.dimensions = subject.dimensions;
  t.frames = frames;
  for (std::int64_t i : indices) {
    if (i < 0 || i >= static_cast<std::int64_t>(subject.poses.size())) {
      throw InvalidInputError("sequence truth: frame index " + std::to_string(i) + " outside the motion");
    }
    const auto k = static_cast<std::size_t>(i);
    t.poses.push_back(subject.poses[k]);
    t.joints.push_back(subject.joints[k]);
    t.floor.push_back(subject.floor[k]);
  }
  return t;
}

std::string truth_to_json(const SequenceTruth& t) {
  kinematics::UpperBodyDimensions d = t.dimensions;
  const kinematics::Body body = kinematics::upper_body(d);
  json dims = json::object();
  for (const auto& [name, value] : dimension_fields(d)) dims[name] = *value;
  json frames = json::array();
  for (std::size_t f = 0; f < t.frames.size(); ++f) {
    json joints = json::object();
    for (std::size_t k = 0; k < kScoredJoints.size(); ++k) joints[kScoredJoints[k]] = vec_json(t.joints[f][k]);
    frames.push_back({{"frame", t.frames[f]}, {"pose", pose_json(body, t.poses[f])}, {"joints", joints}, {"floor", t.floor[f]}});
  }
  const json o = {{"format", "jointlimits-tracking-subject"}, {"version", 1}, {"source", t.source},
                  {"body", "upper_body"},                     {"dimensions", dims}, {"frames", frames}};
  return o.dump(1) + "\n";
}

namespace {

json parse_json(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    throw DataError(source + ": byte " + std::to_string(e.byte) + ": not valid JSON");
  } catch (const json::exception& e) {  // e.g. a number out of range
    throw DataError(source + ": not valid JSON (" + e.what() + ")");
  }
}

}  // namespace

DepthNoise depth_noise_from_json(const std::string& text, const std::string& source, double surface_sigma) {
  const json o = parse_json(text, source);
  const TruthReader r(source);
  const json& cam = r.member(o, "", "camera");
  DepthNoise n;
  n.centre = r.vector(r.member(cam, "/camera", "p_WC"), "/camera/p_WC", 3);
  const json& rows = r.array(r.member(cam, "/camera", "R_WC_rows"), "/camera/R_WC_rows", 3);
  if (rows.size() != 3) r.fail("/camera/R_WC_rows", "expected 3 rows, found " + std::to_string(rows.size()));
  for (std::size_t k = 0; k < 3; ++k) {
    const std::string at = "/camera/R_WC_rows/" + std::to_string(k);
    n.axis[static_cast<Eigen::Index>(k)] = r.vector(rows[k], at, 3)[2];  // R_WC's third column: the optical axis
  }
  if (!(n.axis.norm() > 0.5)) r.fail("/camera/R_WC_rows", "the optical axis (third column) is not a unit vector");
  n.focal_px = r.positive(r.member(cam, "/camera", "focal_px"), "/camera/focal_px");
  n.baseline_m = r.positive(r.member(cam, "/camera", "baseline_m"), "/camera/baseline_m");
  n.sigma_d_px = r.number(r.member(r.member(o, "", "noise"), "/noise", "sigma_disparity_px"), "/noise/sigma_disparity_px");
  if (!(n.sigma_d_px >= 0.0)) r.fail("/noise/sigma_disparity_px", "expected a number ≥ 0");
  n.surface_sigma = surface_sigma;
  return n;
}

SequenceTruth truth_from_json(const std::string& text, const std::string& source) {
  const json o = parse_json(text, source);
  const TruthReader r(source);
  if (r.string(r.member(o, "", "format"), "/format") != "jointlimits-tracking-subject") r.fail("/format", "not a tracking subject file");
  r.integer(r.member(o, "", "version"), "/version", 1, 1);
  if (r.string(r.member(o, "", "body"), "/body") != "upper_body") r.fail("/body", "only the built-in 'upper_body' is known");
  SequenceTruth t;
  t.source = r.string(r.member(o, "", "source"), "/source");
  const json& dims = r.member(o, "", "dimensions");
  for (const auto& [name, value] : dimension_fields(t.dimensions)) *value = r.number(r.member(dims, "/dimensions", name), std::string("/dimensions/") + name);
  const kinematics::Body body = [&] {
    try {
      return kinematics::upper_body(t.dimensions);
    } catch (const InvalidInputError& e) {
      r.fail("/dimensions", e.what());
    }
  }();
  const json& frames = r.array(r.member(o, "", "frames"), "/frames", kMaxFrames);
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const std::string p = "/frames/" + std::to_string(f);
    t.frames.push_back(r.integer(r.member(frames[f], p, "frame"), p + "/frame", -(std::int64_t{1} << 53), std::int64_t{1} << 53));
    t.poses.push_back(r.pose(r.member(frames[f], p, "pose"), p + "/pose", body));
    std::array<Vector3d, 4> joints;
    const json& jo = r.member(frames[f], p, "joints");
    for (std::size_t k = 0; k < kScoredJoints.size(); ++k) {
      joints[k] = r.vector(r.member(jo, p + "/joints", kScoredJoints[k]), p + "/joints/" + kScoredJoints[k], 3);
    }
    t.joints.push_back(joints);
    t.floor.push_back(r.number(r.member(frames[f], p, "floor"), p + "/floor"));
  }
  return t;
}

SequenceTruth read_truth(const std::string& path) { return truth_from_json(io::read_file(path), path); }

SequenceBody sequence_body(const SequenceTruth& truth, const std::vector<io::CloudFrame>& clouds, bool fit) {
  if (truth.poses.empty() || truth.frames.empty() || clouds.empty()) throw InvalidInputError("sequence body: no frame");
  SoftBodyParams params;
  params.attachment = Attachment::kNearestSegment;
  SequenceBody out{upper_body_soft_body(truth.dimensions, {}, params), std::nullopt, clouds.front().frame == truth.frames.front()};
  if (fit && out.first_frame_matches) {
    out.trunk = fit_trunk(out.body, truth.poses.front(), clouds.front().points);
    out.body = out.trunk->body;
  }
  return out;
}

namespace {

// The last step, difference(before, pose), with the angles of Euler and hinge joints taken the
// shorter way round: a joint whose angle was re-expressed one turn away (a projection across
// ±π, solver/projection.hpp) has not spun a whole turn.
Eigen::VectorXd last_step(const kinematics::Body& body, const kinematics::BodyPose& before, const kinematics::BodyPose& pose) {
  Eigen::VectorXd v = kinematics::difference(body, before, pose);
  for (int j = 0; j < body.size(); ++j) {
    const kinematics::JointType t = body.joint(j).type;
    if (t != kinematics::JointType::kEuler2 && t != kinematics::JointType::kHinge) continue;
    for (int k = body.tangent_offset(j); k < body.tangent_offset(j) + body.joint_dof(j); ++k) v[k] = rotation::wrap_angle(v[k]);
  }
  return v;
}

// The number of limited chains, and whether chain c's limited joints all have a margin ≥ 0
// (NaN counts as invalid).
int chain_count(const std::vector<LimitedJoint>& limited) {
  int chains = 0;
  for (const LimitedJoint& j : limited) chains = std::max(chains, j.chain + 1);
  return chains;
}
bool chain_valid(const std::vector<LimitedJoint>& limited, const std::vector<double>& margins, int c) {
  for (std::size_t k = 0; k < limited.size(); ++k) {
    if (limited[k].chain == c && !(margins[k] >= 0.0)) return false;
  }
  return true;
}

// Prediction::kWithinLimits: the constant-velocity prediction from `before` and `pose`, each
// limited chain that is valid at `pose` and invalid at the prediction scaled back to a valid
// fraction of its velocity, by bisection between 0 (valid) and 1 (invalid).
kinematics::BodyPose predict_within_limits(const Tracker& tracker, const kinematics::BodyPose& before, const kinematics::BodyPose& pose) {
  const kinematics::Body& body = tracker.body();
  Eigen::VectorXd v = last_step(body, before, pose);
  kinematics::BodyPose predicted = kinematics::retract(body, pose, v);
  const std::vector<LimitedJoint>& limited = tracker.limited_joints();
  if (!tracker.params().enforce_limits || limited.empty()) return predicted;
  const int chains = chain_count(limited);
  const std::vector<double> now = tracker.margins(pose);
  const std::vector<double> ahead = tracker.margins(predicted);
  for (int c = 0; c < chains; ++c) {
    if (chain_valid(limited, ahead, c) || !chain_valid(limited, now, c)) continue;
    // The chain's joints are its own: scaling their tangent components leaves the others'.
    auto scaled = [&](double t) {
      Eigen::VectorXd w = v;
      for (const LimitedJoint& j : limited) {
        if (j.chain == c) w.segment(body.tangent_offset(j.body_joint), body.joint_dof(j.body_joint)) *= t;
      }
      return w;
    };
    double lo = 0.0, hi = 1.0;  // valid at lo, invalid at hi
    for (int it = 0; it < 8; ++it) {
      const double mid = 0.5 * (lo + hi);
      (chain_valid(limited, tracker.margins(kinematics::retract(body, pose, scaled(mid))), c) ? lo : hi) = mid;
    }
    v = scaled(lo);
  }
  return kinematics::retract(body, pose, v);
}

}  // namespace

kinematics::BodyPose predict(const Tracker& tracker, const kinematics::BodyPose& before, const kinematics::BodyPose& last,
                             Prediction prediction) {
  kinematics::check_pose(tracker.body(), before);
  kinematics::check_pose(tracker.body(), last);
  switch (prediction) {
    case Prediction::kPrevious: return last;
    case Prediction::kConstantVelocity:
      return kinematics::retract(tracker.body(), last, last_step(tracker.body(), before, last));
    case Prediction::kWithinLimits: return predict_within_limits(tracker, before, last);
    case Prediction::kTruth: throw InvalidInputError("track: the prediction from the truth needs the truth of the frame");
  }
  return last;
}

namespace {

// search_limbs' scorer: the points, the field of the joints the chain does not move (kept from
// the start), and per candidate that of the joints it moves, combined as SoftBody::residuals
// would (max under kNearestSegment, sum under kSum): Σ min(D_i², L²).
struct LimbScorer {
  const SoftBody& soft;
  Eigen::Matrix3Xd points;
  std::vector<char> moved;  // per body joint: in the chain's subtree
  Eigen::VectorXd rest_largest, rest_sum, largest, sum;
  kinematics::BodyData kin;
  SoftBodyData data;

  LimbScorer(const SoftBody& s, Eigen::Matrix3Xd p, std::vector<char> m, const kinematics::BodyPose& start) : soft(s), points(std::move(p)), moved(std::move(m)) {
    const auto n = points.cols();
    rest_largest.resize(n);
    rest_sum.resize(n);
    largest.resize(n);
    sum.resize(n);
    kinematics::forward_kinematics(soft.body(), start, kin);
    soft.prepare(kin, data);
    std::vector<char> rest(moved.size());
    for (std::size_t j = 0; j < moved.size(); ++j) rest[j] = moved[j] != 0 ? 0 : 1;
    soft.segment_fields(data, points, rest, rest_largest, rest_sum);
  }

  double operator()(const kinematics::BodyPose& pose) {
    kinematics::forward_kinematics(soft.body(), pose, kin);
    soft.prepare(kin, data);
    soft.segment_fields(data, points, moved, largest, sum);
    const bool nearest = soft.params().attachment == Attachment::kNearestSegment;
    const double level = soft.params().level;
    const double cap = level * level;
    double score = 0.0;
    for (Eigen::Index i = 0; i < points.cols(); ++i) {
      const double field = nearest ? std::max(rest_largest[i], largest[i]) : rest_sum[i] + sum[i];
      const double d = level - field;
      score += std::min(d * d, cap);
    }
    return std::isnan(score) ? std::numeric_limits<double>::infinity() : score;
  }
};

// The candidates' tangent moves of a d-DOF joint: step and 2·step along each normalised
// direction of {−1, 0, 1}^d other than 0, in the order of the base-3 code of the direction.
std::vector<Eigen::VectorXd> limb_moves(int dof, double step) {
  std::vector<Eigen::VectorXd> out;
  int codes = 1;
  for (int k = 0; k < dof; ++k) codes *= 3;
  for (int code = 0; code < codes; ++code) {
    Eigen::VectorXd d(dof);
    for (int k = 0, c = code; k < dof; ++k, c /= 3) d[k] = static_cast<double>(c % 3 - 1);
    if (d.squaredNorm() == 0.0) continue;
    d.normalize();
    out.push_back(step * d);
    out.push_back(2.0 * step * d);
  }
  return out;
}

void check_limb_search(const LimbSearch& search) {
  if (!(search.step > 0.0 && search.step <= 0.5 * std::numbers::pi)) {
    throw InvalidInputError("limb search: the step must be in (0, 90°]; got " + io::number_text(search.step * kDegrees) + "°");
  }
  if (search.keep < 1 || search.points < 1) {
    throw InvalidInputError("limb search: keep and points must be at least 1; got " + std::to_string(search.keep) + " and " +
                            std::to_string(search.points));
  }
  if (!(search.threshold >= 0.0 && std::isfinite(search.threshold))) {
    throw InvalidInputError("limb search: the threshold must be finite and ≥ 0; got " + io::number_text(search.threshold));
  }
}

}  // namespace

kinematics::BodyPose search_limbs(const Tracker& tracker, const kinematics::BodyPose& start, const Eigen::Ref<const Eigen::Matrix3Xd>& cloud,
                                  const LimbSearch& search) {
  check_limb_search(search);
  const SoftBody& soft = tracker.soft_body();
  const kinematics::Body& body = tracker.body();
  kinematics::check_pose(body, start);
  const std::vector<LimitedJoint>& limited = tracker.limited_joints();
  const double cap = soft.params().level * soft.params().level;
  kinematics::BodyPose pose = start;
  kinematics::BodyData kin;
  using Scored = std::pair<double, kinematics::BodyPose>;
  for (int c = 0; c < chain_count(limited); ++c) {
    std::vector<int> joints;
    for (const LimitedJoint& j : limited) {
      if (j.chain == c) joints.push_back(j.body_joint);
    }
    if (joints.empty()) continue;
    // Parents first: in a kinematic tree a parent's index is below its child's.
    std::sort(joints.begin(), joints.end());
    const int first = joints.front();
    // The chain's reach at the start: from its first joint to its farthest descendant's origin,
    // plus 15 cm. A bent arm's is shorter than a straight one's, and so are the points scored:
    // the longest path of joint offsets instead (the reach of any pose) scored more of the
    // trunk's points and tracked worse (docs/tracking.md, "Limb search").
    kinematics::forward_kinematics(body, pose, kin);
    const Vector3d origin = kin.frames[static_cast<std::size_t>(first)].origin;
    double reach = 0.0;
    for (int j = 0; j < body.size(); ++j) {
      if (j != first && body.is_ancestor(first, j)) reach = std::max(reach, (kin.frames[static_cast<std::size_t>(j)].origin - origin).norm());
    }
    reach += 0.15;
    std::vector<Eigen::Index> near;
    for (Eigen::Index i = 0; i < cloud.cols(); ++i) {
      if (cloud.col(i).allFinite() && (cloud.col(i) - origin).norm() < reach) near.push_back(i);
    }
    if (near.empty()) continue;
    const std::size_t stride = (near.size() + static_cast<std::size_t>(search.points) - 1) / static_cast<std::size_t>(search.points);
    Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>((near.size() + stride - 1) / stride));
    for (std::size_t k = 0, o = 0; k < near.size(); k += stride, ++o) points.col(static_cast<Eigen::Index>(o)) = cloud.col(near[k]);
    std::vector<char> moved(static_cast<std::size_t>(body.size()), 0);
    for (int j = 0; j < body.size(); ++j) moved[static_cast<std::size_t>(j)] = j == first || body.is_ancestor(first, j) ? 1 : 0;
    LimbScorer score(soft, std::move(points), std::move(moved), pose);
    const bool limited_search = tracker.params().enforce_limits;
    const double base = score(pose);
    std::vector<Scored> level{{base, pose}};
    for (const int j : joints) {
      const int dof = body.joint_dof(j);
      const std::vector<Eigen::VectorXd> moves = limb_moves(dof, search.step);
      std::vector<Scored> next = level;
      for (const Scored& from : level) {
        for (const Eigen::VectorXd& m : moves) {
          Eigen::VectorXd delta = Eigen::VectorXd::Zero(body.dof());
          delta.segment(body.tangent_offset(j), dof) = m;
          kinematics::BodyPose candidate = kinematics::retract(body, from.second, delta);
          if (limited_search && !chain_valid(limited, tracker.margins(candidate), c)) continue;
          const double value = score(candidate);
          next.emplace_back(value, std::move(candidate));
        }
      }
      // Stable: on equal scores the earlier candidate (the start first) stays ahead.
      std::stable_sort(next.begin(), next.end(), [](const Scored& a, const Scored& b) { return a.first < b.first; });
      if (next.size() > static_cast<std::size_t>(search.keep)) next.resize(static_cast<std::size_t>(search.keep));
      level = std::move(next);
    }
    // Only the chain's joints are taken: retract renormalises every ball joint, which must not
    // touch the others.
    if (level.front().first < base - search.threshold * cap) {
      for (const int j : joints) pose.joints[static_cast<std::size_t>(j)] = level.front().second.joints[static_cast<std::size_t>(j)];
    }
  }
  return pose;
}

double fit_score(const Tracker& tracker, const FrameFit& fit, std::size_t points) {
  const double s = tracker.params().robust.scale;
  const double dropped = static_cast<double>(points) - static_cast<double>(fit.inliers);
  const double score = fit.cost + std::max(0.0, dropped) * s * s;
  return std::isnan(score) ? std::numeric_limits<double>::infinity() : score;
}

namespace {

bool same_pose(const kinematics::BodyPose& a, const kinematics::BodyPose& b) {
  if (a.root_translation != b.root_translation || a.joints.size() != b.joints.size()) return false;
  for (std::size_t j = 0; j < a.joints.size(); ++j) {
    if (a.joints[j].rotation.coeffs() != b.joints[j].rotation.coeffs() || a.joints[j].angles != b.joints[j].angles) return false;
  }
  return true;
}

}  // namespace

TrackRun track_sequence(const Tracker& tracker, const kinematics::BodyPose& start, const std::vector<io::CloudFrame>& clouds,
                        const SequenceTruth* truth, Prediction prediction, int starts, const std::optional<LimbSearch>& limb_search) {
  if (starts < 1 || starts > 3) throw InvalidInputError("track: starts must be 1, 2 or 3; got " + std::to_string(starts));
  if (truth != nullptr && truth->frames.size() != clouds.size()) {
    throw InvalidInputError("track: " + std::to_string(clouds.size()) + " clouds but the truth has " +
                            std::to_string(truth->frames.size()) + " frames");
  }
  if (prediction == Prediction::kTruth && truth == nullptr) throw InvalidInputError("track: starting every frame at the truth needs the truth");
  if (limb_search) check_limb_search(*limb_search);
  TrackRun run;
  run.truth = truth;
  kinematics::BodyPose pose = start;
  double error_sum[2] = {0.0, 0.0}, floor_sum = 0.0, ms_sum = 0.0, it_sum = 0.0;
  double rotation_sum = 0.0, twist_sum = 0.0;
  int rotation_count = 0, twist_count = 0;
  TrackSummary& s = run.summary;
  for (std::size_t f = 0; f < clouds.size(); ++f) {
    TrackedFrame out;
    out.frame = clouds[f].frame;
    out.time = clouds[f].time;
    out.points = static_cast<int>(clouds[f].points.cols());
    kinematics::BodyPose predicted = pose;
    if (prediction == Prediction::kTruth) {
      predicted = truth->poses[f];
    } else if (f >= 2) {
      predicted = predict(tracker, run.frames[f - 2].fit.pose, pose, prediction);
    }
    // The starts (one before frame 2: no velocity yet), fitted in parallel; the lowest fit_score
    // wins, the earlier start on ties, so the result does not depend on the threads.
    // A start equal to an earlier one is not fitted again.
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<kinematics::BodyPose> from{predicted};
    std::vector<int> label{0};  // TrackedFrame::start
    auto add = [&](kinematics::BodyPose p, int which) {
      for (const kinematics::BodyPose& q : from) {
        if (same_pose(p, q)) return false;
      }
      from.push_back(std::move(p));
      label.push_back(which);
      return true;
    };
    if (starts > 1 && f >= 2) add(pose, 1);
    if (starts > 2 && f >= 2) add(predict(tracker, run.frames[f - 2].fit.pose, pose, Prediction::kConstantVelocity), 2);
    if (limb_search && f >= 1 && prediction != Prediction::kTruth) {
      s.searched_frames += add(search_limbs(tracker, predicted, clouds[f].points, *limb_search), 3) ? 1 : 0;
    }
    std::vector<FrameFit> fits(from.size());
    parallel::parallel_for(
        from.size(), [&](std::size_t b, std::size_t e) {
          for (std::size_t k = b; k < e; ++k) fits[k] = tracker.fit(from[k], clouds[f].points);
        },
        1);
    const auto n = static_cast<std::size_t>(clouds[f].points.cols());
    std::size_t kept = 0;
    double best = fit_score(tracker, fits[0], n);
    for (std::size_t k = 1; k < fits.size(); ++k) {
      const double score = fit_score(tracker, fits[k], n);
      if (score < best) {
        best = score;
        kept = k;
      }
    }
    out.fit = std::move(fits[kept]);
    out.start = label[kept];
    out.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    pose = out.fit.pose;
    if (truth != nullptr) {
      const std::array<Vector3d, 4> at = scored_joints(tracker.body(), pose);
      std::array<double, 4> e{};
      for (std::size_t k = 0; k < 4; ++k) {
        e[k] = (at[k] - truth->joints[f][k]).norm();
        out.max_error = std::max(out.max_error, e[k]);
      }
      out.errors = e;
      out.failure = out.max_error > kFailureDistance;
      error_sum[0] += 0.5 * (e[0] + e[2]);
      error_sum[1] += 0.5 * (e[1] + e[3]);
      floor_sum += truth->floor[f];
      for (const LimitedJoint& lj : tracker.limited_joints()) {
        const auto j = static_cast<std::size_t>(lj.body_joint);
        const kinematics::JointState& got = pose.joints[j];
        const kinematics::JointState& want = truth->poses[f].joints[j];
        const int dof = tracker.body().joint_dof(lj.body_joint);
        if (dof == 3) {
          rotation_sum += rotation::angular_distance(got.rotation, want.rotation) * kDegrees;
          ++rotation_count;
        } else if (dof == 2) {
          const double d = std::abs(rotation::wrap_angle(got.angles[1] - want.angles[1])) * kDegrees;
          twist_sum += d;
          ++twist_count;
          s.over_twisted += d > 90.0 ? 1 : 0;
        }
      }
    }
    ++s.frames;
    s.invalid_frames += out.fit.valid ? 0 : 1;
    s.failures += out.failure ? 1 : 0;
    s.projected_frames += out.fit.projected ? 1 : 0;
    s.start_projected_frames += out.fit.start_projected ? 1 : 0;
    s.restarted_frames += out.start != 0 ? 1 : 0;
    ms_sum += out.milliseconds;
    s.max_ms = std::max(s.max_ms, out.milliseconds);
    it_sum += out.fit.iterations;
    run.frames.push_back(std::move(out));
  }
  if (s.frames > 0) {
    const double n = s.frames;
    s.mean_ms = ms_sum / n;
    s.mean_iterations = it_sum / n;
    if (truth != nullptr) {
      s.elbow_error_mm = 1000.0 * error_sum[0] / n;
      s.wrist_error_mm = 1000.0 * error_sum[1] / n;
      s.floor_mm = 1000.0 * floor_sum / n;
      if (rotation_count > 0) s.shoulder_error_deg = rotation_sum / rotation_count;
      if (twist_count > 0) s.twist_error_deg = twist_sum / twist_count;
    }
  }
  return run;
}

std::string track_csv(const Tracker& tracker, const TrackRun& run) {
  const kinematics::Body& body = tracker.body();
  const bool scored = !run.frames.empty() && run.frames.front().errors.has_value();
  std::string out = "frame,time,points,iterations,milliseconds,cost,inliers,valid,projected,start_projected";
  for (const LimitedJoint& j : tracker.limited_joints()) out += "," + body.joint(j.body_joint).name + ".margin";
  // The angles of 1- and 2-DOF limited joints (the elbows' flexion and twist), degrees, and
  // with truth the true ones: where an over-twisted or backward-bent elbow shows.
  std::vector<int> angled;
  for (const LimitedJoint& j : tracker.limited_joints()) {
    if (body.joint_dof(j.body_joint) > 2) continue;
    angled.push_back(j.body_joint);
    for (int a = 0; a < body.joint_dof(j.body_joint); ++a) {
      const std::string name = body.joint(j.body_joint).name + ".a" + std::to_string(a + 1) + "_deg";
      out += "," + name;
      if (scored) out += ",true_" + name;
    }
  }
  if (scored) {
    for (const char* name : kScoredJoints) out += std::string(",") + name + ".error_mm";
    out += ",max_error_mm,failure";
  }
  out += ",start\n";  // last, so that the columns before it keep their places
  for (std::size_t index = 0; index < run.frames.size(); ++index) {
    const TrackedFrame& f = run.frames[index];
    io::append_integer(out, f.frame);
    for (double v : {f.time, static_cast<double>(f.points), static_cast<double>(f.fit.iterations), f.milliseconds, f.fit.cost,
                     static_cast<double>(f.fit.inliers)}) {
      out += ",";
      io::append_number(out, v);
    }
    out += f.fit.valid ? ",1" : ",0";
    out += f.fit.projected ? ",1" : ",0";
    out += f.fit.start_projected ? ",1" : ",0";
    for (double g : f.fit.margins) {
      out += ",";
      io::append_number(out, g);
    }
    for (int j : angled) {
      for (int a = 0; a < body.joint_dof(j); ++a) {
        out += ",";
        io::append_number(out, f.fit.pose.joints[static_cast<std::size_t>(j)].angles[a] * kDegrees);
        if (run.truth != nullptr) {
          out += ",";
          io::append_number(out, run.truth->poses[index].joints[static_cast<std::size_t>(j)].angles[a] * kDegrees);
        }
      }
    }
    if (scored && f.errors) {
      for (double e : *f.errors) {
        out += ",";
        io::append_number(out, 1000.0 * e);
      }
      out += ",";
      io::append_number(out, 1000.0 * f.max_error);
      out += f.failure ? ",1" : ",0";
    }
    out += ",";
    io::append_integer(out, f.start);
    out += "\n";
  }
  return out;
}

io::SkeletonMotion skeleton_motion(const kinematics::Body& body, const std::vector<kinematics::BodyPose>& poses, double rate,
                                   std::string source) {
  if (!(rate > 0.0) || !std::isfinite(rate)) throw InvalidInputError("skeleton motion: the rate must be positive");
  io::SkeletonMotion m;
  m.source = std::move(source);
  m.format = "bvh";
  m.rate = rate;
  m.frame_count = static_cast<std::int64_t>(poses.size());
  std::vector<bool> leaf(static_cast<std::size_t>(body.size()), true);
  for (int j = 1; j < body.size(); ++j) leaf[static_cast<std::size_t>(body.parent(j))] = false;
  for (int j = 0; j < body.size(); ++j) {
    const kinematics::JointSpec& spec = body.joint(j);
    io::SkeletonJoint sj;
    sj.name = spec.name;
    sj.parent = spec.parent;
    sj.offset = spec.offset;
    sj.end_site = j > 0 && leaf[static_cast<std::size_t>(j)] && spec.type == kinematics::JointType::kFixed &&
                  spec.rest.angularDistance(Eigen::Quaterniond::Identity()) < 1e-12;
    if (!sj.end_site) sj.channels = {"Zrotation", "Xrotation", "Yrotation"};
    m.joints.push_back(std::move(sj));
  }
  m.root_translation.resize(3, m.frame_count);
  m.local_rotations.reserve(poses.size() * static_cast<std::size_t>(body.size()));
  for (std::size_t f = 0; f < poses.size(); ++f) {
    kinematics::check_pose(body, poses[f]);
    m.root_translation.col(static_cast<Eigen::Index>(f)) = poses[f].root_translation;
    for (int j = 0; j < body.size(); ++j) {
      const kinematics::JointSpec& spec = body.joint(j);
      m.local_rotations.push_back((spec.rest * kinematics::joint_motion(spec, poses[f].joints[static_cast<std::size_t>(j)])).normalized());
    }
  }
  return m;
}

}  // namespace jointlimits::tracking

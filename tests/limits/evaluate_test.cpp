// Tests of evaluation: frame sets, probe classes, scoring against a ground truth, margin choice.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "jointlimits/core/error.hpp"
#include "jointlimits/limits/baselines.hpp"
#include "jointlimits/limits/evaluate.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/synthetic/evaluation.hpp"

namespace jl = jointlimits;
using jl::limits::FrameSet;
using jl::limits::JointPose;
using jl::limits::ProbeSet;
using Frame = std::vector<std::optional<JointPose>>;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- helpers ------------------------------------------------------------------------------

// A column of a pose table; `values` has one column per frame (NaN columns = unknown).
jl::io::PoseColumn column(std::string joint, int dof, Eigen::MatrixXd values) {
  jl::io::PoseColumn c;
  c.joint = std::move(joint);
  c.dof = dof;
  c.values = std::move(values);
  for (Eigen::Index f = 0; f < c.values.cols(); ++f) c.missing += std::isnan(c.values(0, f)) ? 1 : 0;
  return c;
}

jl::io::PoseTable table(std::vector<jl::io::PoseColumn> cols) {
  jl::io::PoseTable t;
  const Eigen::Index n = cols.empty() ? 0 : cols.front().values.cols();
  for (Eigen::Index f = 0; f < n; ++f) t.frame.push_back(f);
  t.joints = std::move(cols);
  return t;
}

Eigen::Vector4d wxyz(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }

// The documented product metric, by brute force: 2·min|q_a ∓ q_b| (wxyz) for 3 DOF, Euclidean
// distance of the angles for 1 and 2 DOF.
double frame_distance(const std::vector<int>& dof, const Frame& a, const Frame& b) {
  double s = 0.0;
  for (std::size_t j = 0; j < dof.size(); ++j) {
    if (dof[j] == 3) {
      const Eigen::Vector4d qa = wxyz(a[j]->rotation.normalized()), qb = wxyz(b[j]->rotation.normalized());
      const double d = 2.0 * std::min((qa - qb).norm(), (qa + qb).norm());
      s += d * d;
    } else {
      s += (a[j]->angles.head(dof[j]) - b[j]->angles.head(dof[j])).squaredNorm();
    }
  }
  return std::sqrt(s);
}

double nearest_brute_force(const FrameSet& train, const Frame& f) {
  double best = std::numeric_limits<double>::infinity();
  for (const Frame& t : train.frames) best = std::min(best, frame_distance(train.dof, f, t));
  return best;
}

bool same_pose(const JointPose& a, const JointPose& b) {
  if (a.dof != b.dof) return false;
  if (a.dof == 3) return a.rotation.coeffs() == b.rotation.coeffs();
  return a.angles.head(a.dof) == b.angles.head(b.dof);
}

bool same_frames(const FrameSet& a, const FrameSet& b) {
  if (a.joints != b.joints || a.dof != b.dof || a.frames.size() != b.frames.size()) return false;
  for (std::size_t i = 0; i < a.frames.size(); ++i) {
    for (std::size_t j = 0; j < a.joints.size(); ++j) {
      if (a.frames[i][j].has_value() != b.frames[i][j].has_value()) return false;
      if (a.frames[i][j] && !same_pose(*a.frames[i][j], *b.frames[i][j])) return false;
    }
  }
  return true;
}

const ProbeSet& probe(const std::vector<ProbeSet>& probes, const std::string& name) {
  for (const ProbeSet& p : probes) {
    if (p.name == name) return p;
  }
  throw std::runtime_error("no probe class '" + name + "'");
}

const jl::limits::ProbeScore& score_of(const jl::limits::LimitsScore& s, const std::string& name) {
  for (const auto& p : s.probes) {
    if (p.probe == name) return p;
  }
  throw std::runtime_error("no probe score '" + name + "'");
}

class AcceptAll final : public jl::limits::FrameLimits {
 public:
  [[nodiscard]] std::string name() const override { return "accept-all"; }
  [[nodiscard]] bool valid(std::span<const std::string>, std::span<const std::optional<JointPose>>) const override {
    return true;
  }
};

jl::limits::EvaluationOptions small_options(std::uint64_t seed = 12345) {
  jl::limits::EvaluationOptions o;
  o.uniform_probes = 2000;
  o.extreme_probes = 500;
  o.near_probes = 500;
  o.near_margins = {5.0 * kDeg, 10.0 * kDeg};
  o.recombined_probes = 500;
  o.seed = seed;
  return o;
}

// Built once: a 20000-frame sweep of the synthetic subject, its box and small probe classes.
struct Fixture {
  jl::io::PoseTable table;
  FrameSet train;
  jl::limits::EulerBoxLimits box;
  std::vector<ProbeSet> probes;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    const jl::synthetic::SyntheticArm arm;
    Fixture x{arm.sweep(20000, 1), {}, {}, {}};
    x.train = FrameSet::from_tables({x.table}, FrameSet::joints_of({x.table}));
    x.box = jl::limits::EulerBoxLimits::fit({x.table});
    x.probes = jl::limits::make_probes(x.train, x.box, small_options());
    return x;
  }();
  return f;
}

}  // namespace

// ---- FrameSet -----------------------------------------------------------------------------

TEST(EvaluateFrameSet, KeepsOnlyFramesWithEveryListedJointKnown) {
  const Eigen::Quaterniond q0 = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  const Eigen::Quaterniond q2 = Eigen::Quaterniond(Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond q3 = Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Quaterniond q4 = Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()));
  // Table A: 5 frames; shoulder unknown in frame 1, elbow unknown in frame 3.
  Eigen::MatrixXd sa(4, 5), ea(2, 5);
  sa.col(0) = wxyz(q0);
  sa.col(1).setConstant(kNaN);
  sa.col(2) = wxyz(q2);
  sa.col(3) = wxyz(q3);
  sa.col(4) = wxyz(q4);
  ea << 0.1, 0.2, 0.3, kNaN, 0.5,  //
      -0.1, -0.2, -0.3, kNaN, -0.5;
  const auto a = table({column("shoulder", 3, sa), column("elbow", 2, ea)});
  ASSERT_EQ(a.joints[0].missing, 1);
  ASSERT_EQ(a.joints[1].missing, 1);
  // Table B: the joints in the other order; 3 frames, elbow unknown in frame 0.
  Eigen::MatrixXd sb(4, 3), eb(2, 3);
  sb.col(0) = wxyz(q4);
  sb.col(1) = wxyz(q3);
  sb.col(2) = wxyz(q0);
  eb << kNaN, 1.0, 1.5,  //
      kNaN, 0.7, 0.9;
  const auto b = table({column("elbow", 2, eb), column("shoulder", 3, sb)});

  const FrameSet s = FrameSet::from_tables({a, b}, {"shoulder", "elbow"});
  EXPECT_EQ(s.joints, (std::vector<std::string>{"shoulder", "elbow"}));
  EXPECT_EQ(s.dof, (std::vector<int>{3, 2}));
  ASSERT_EQ(s.frames.size(), 5u);  // A: 0, 2, 4; B: 1, 2
  const std::vector<Eigen::Quaterniond> want_q{q0, q2, q4, q3, q0};
  const std::vector<Eigen::Vector2d> want_e{{0.1, -0.1}, {0.3, -0.3}, {0.5, -0.5}, {1.0, 0.7}, {1.5, 0.9}};
  for (std::size_t i = 0; i < s.frames.size(); ++i) {
    SCOPED_TRACE(i);
    ASSERT_EQ(s.frames[i].size(), 2u);
    ASSERT_TRUE(s.frames[i][0].has_value());
    ASSERT_TRUE(s.frames[i][1].has_value());
    EXPECT_EQ(s.frames[i][0]->dof, 3);
    EXPECT_EQ(s.frames[i][1]->dof, 2);
    EXPECT_LT(jl::rotation::angular_distance(s.frames[i][0]->rotation, want_q[i]), 1e-12);
    EXPECT_EQ(s.frames[i][1]->angles, want_e[i]);
  }

  // Listing only the elbow keeps the frames with an unknown shoulder.
  const FrameSet e = FrameSet::from_tables({a, b}, {"elbow"});
  EXPECT_EQ(e.dof, (std::vector<int>{2}));
  ASSERT_EQ(e.frames.size(), 6u);  // A: 0, 1, 2, 4; B: 1, 2
  EXPECT_EQ(e.frames[1][0]->angles, Eigen::Vector2d(0.2, -0.2));
  // Order of the listed joints is the order of the frame set's joints.
  const FrameSet r = FrameSet::from_tables({a}, {"elbow", "shoulder"});
  ASSERT_EQ(r.frames.size(), 3u);
  EXPECT_EQ(r.dof, (std::vector<int>{2, 3}));
  EXPECT_EQ(r.frames[2][0]->angles, Eigen::Vector2d(0.5, -0.5));

  EXPECT_EQ(FrameSet::joints_of({a, b}), (std::vector<std::string>{"shoulder", "elbow"}));
  EXPECT_EQ(FrameSet::joints_of({b, a}), (std::vector<std::string>{"elbow", "shoulder"}));
  EXPECT_TRUE(FrameSet::joints_of({}).empty());
}

TEST(EvaluateFrameSet, MissingJointOrDofMismatchIsAnError) {
  Eigen::MatrixXd s(4, 2), e(2, 2), e1(1, 2);
  s << 1, 1, 0, 0, 0, 0, 0, 0;
  e << 0.1, 0.2, 0.3, 0.4;
  e1 << 0.1, 0.2;
  const auto a = table({column("shoulder", 3, s), column("elbow", 2, e)});
  const auto no_elbow = table({column("shoulder", 3, s)});
  const auto elbow_1dof = table({column("shoulder", 3, s), column("elbow", 1, e1)});
  EXPECT_THROW((void)FrameSet::from_tables({a}, {"shoulder", "wrist"}), jl::InvalidInputError);
  EXPECT_THROW((void)FrameSet::from_tables({a, no_elbow}, {"shoulder", "elbow"}), jl::InvalidInputError);
  EXPECT_THROW((void)FrameSet::from_tables({a, elbow_1dof}, {"shoulder", "elbow"}), jl::InvalidInputError);
  EXPECT_THROW((void)FrameSet::from_tables({elbow_1dof, a}, {"elbow"}), jl::InvalidInputError);
  // Without the mismatched joint the same tables are fine.
  EXPECT_EQ(FrameSet::from_tables({a, elbow_1dof, no_elbow}, {"shoulder"}).frames.size(), 6u);
}

// ---- make_probes --------------------------------------------------------------------------

TEST(EvaluateProbes, ClassesAreNamedFilledAndDeterministic) {
  const Fixture& fx = fixture();
  const auto& probes = fx.probes;
  std::vector<std::string> names;
  for (const auto& p : probes) names.push_back(p.name);
  EXPECT_EQ(names, (std::vector<std::string>{"uniform", "extreme 3°", "near 5°", "near 10°", "recombined"}));
  const std::vector<std::size_t> requested{2000, 500, 500, 500, 500};
  ASSERT_EQ(probes.size(), requested.size());
  for (std::size_t i = 0; i < probes.size(); ++i) {
    SCOPED_TRACE(probes[i].name);
    EXPECT_EQ(probes[i].requested, requested[i]);
    EXPECT_EQ(probes[i].frames.frames.size(), requested[i]);
    EXPECT_EQ(probes[i].frames.joints, fx.train.joints);
    EXPECT_EQ(probes[i].frames.dof, fx.train.dof);
    for (const Frame& f : probes[i].frames.frames) {
      ASSERT_EQ(f.size(), 2u);
      ASSERT_TRUE(f[0] && f[1]);
    }
  }
  // Same seed: identical; another seed: different.
  const auto again = jl::limits::make_probes(fx.train, fx.box, small_options());
  ASSERT_EQ(again.size(), probes.size());
  for (std::size_t i = 0; i < probes.size(); ++i) {
    EXPECT_EQ(again[i].name, probes[i].name);
    EXPECT_TRUE(same_frames(again[i].frames, probes[i].frames)) << probes[i].name;
  }
  const auto other = jl::limits::make_probes(fx.train, fx.box, small_options(777));
  ASSERT_EQ(other.size(), probes.size());
  for (std::size_t i = 0; i < probes.size(); ++i) {
    EXPECT_EQ(other[i].name, probes[i].name);
    EXPECT_FALSE(same_frames(other[i].frames, probes[i].frames)) << probes[i].name;
    ASSERT_FALSE(other[i].frames.frames.empty());
    EXPECT_FALSE(same_pose(*other[i].frames.frames[0][0], *probes[i].frames.frames[0][0])) << probes[i].name;
  }
  // Names follow the options' margins.
  auto o = small_options();
  o.uniform_probes = 10;
  o.extreme_probes = 10;
  o.extreme_margin = 2.5 * kDeg;
  o.near_probes = 10;
  o.near_margins = {7.0 * kDeg};
  o.recombined_probes = 10;
  const auto renamed = jl::limits::make_probes(fx.train, fx.box, o);
  names.clear();
  for (const auto& p : renamed) names.push_back(p.name);
  EXPECT_EQ(names, (std::vector<std::string>{"uniform", "extreme 2.5°", "near 7°", "recombined"}));
}

TEST(EvaluateProbes, EmptyTrainingFramesAreAnError) {
  const Fixture& fx = fixture();
  FrameSet empty{fx.train.joints, fx.train.dof, {}};
  EXPECT_THROW((void)jl::limits::make_probes(empty, fx.box, small_options()), jl::InvalidInputError);
}

TEST(EvaluateProbes, NearProbesAreAtLeastNineTenthsOfTheMarginFromEveryTrainingFrame) {
  const Fixture& fx = fixture();
  for (const double m : {5.0 * kDeg, 10.0 * kDeg}) {
    const ProbeSet& p = probe(fx.probes, m < 7 * kDeg ? "near 5°" : "near 10°");
    SCOPED_TRACE(p.name);
    ASSERT_FALSE(p.frames.frames.empty());
    for (std::size_t i = 0; i < p.frames.frames.size(); ++i) {
      const double d = nearest_brute_force(fx.train, p.frames.frames[i]);
      EXPECT_GE(d, 0.9 * m - 1e-9) << "probe " << i;
      // A training frame moved by m: its source is at most m away.
      EXPECT_LE(d, m + 1e-9) << "probe " << i;
    }
  }
}

TEST(EvaluateProbes, RecombinedProbesJoinTwoTrainingFramesFarFromEveryTrainingFrame) {
  const Fixture& fx = fixture();
  const ProbeSet& p = probe(fx.probes, "recombined");
  const double min_distance = jl::limits::EvaluationOptions{}.recombined_distance;
  ASSERT_FALSE(p.frames.frames.empty());
  for (std::size_t i = 0; i < p.frames.frames.size(); i += 2) {
    const Frame& f = p.frames.frames[i];
    EXPECT_GE(nearest_brute_force(fx.train, f), min_distance - 1e-9) << "probe " << i;
    bool shoulder_seen = false, elbow_seen = false;
    for (const Frame& t : fx.train.frames) {
      shoulder_seen = shoulder_seen || same_pose(*f[0], *t[0]);
      elbow_seen = elbow_seen || same_pose(*f[1], *t[1]);
    }
    EXPECT_TRUE(shoulder_seen && elbow_seen) << "probe " << i;
  }
}

TEST(EvaluateProbes, ExtremeProbesLeaveTheBoxInOneAngleOfOneJoint) {
  const Fixture& fx = fixture();
  const ProbeSet& p = probe(fx.probes, "extreme 3°");
  const double margin = jl::limits::EvaluationOptions{}.extreme_margin;
  ASSERT_FALSE(p.frames.frames.empty());
  std::size_t moved_shoulder = 0, moved_elbow = 0;
  for (std::size_t i = 0; i < p.frames.frames.size(); ++i) {
    const Frame& f = p.frames.frames[i];
    EXPECT_FALSE(fx.box.valid(p.frames.joints, f)) << "probe " << i;
    // Exactly one joint is a training frame's (the other was moved).
    bool shoulder_seen = false, elbow_seen = false;
    for (const Frame& t : fx.train.frames) {
      shoulder_seen = shoulder_seen || same_pose(*f[0], *t[0]);
      elbow_seen = elbow_seen || same_pose(*f[1], *t[1]);
    }
    EXPECT_NE(shoulder_seen, elbow_seen) << "probe " << i;
    // The moved joint has one angle exactly `margin` beyond its box.
    const std::size_t j = shoulder_seen ? 1 : 0;
    (j == 0 ? moved_shoulder : moved_elbow) += 1;
    const jl::limits::EulerBox* b = fx.box.find(p.frames.joints[j]);
    ASSERT_NE(b, nullptr);
    const Eigen::VectorXd a = fx.box.angles(*b, *f[j]);
    int beyond = 0;
    for (int k = 0; k < b->dof; ++k) {
      const auto& ax = b->axes[static_cast<std::size_t>(k)];
      if (std::abs(a[k] - (ax.upper + margin)) < 1e-6 || std::abs(a[k] - (ax.lower - margin)) < 1e-6) ++beyond;
    }
    EXPECT_GE(beyond, 1) << "probe " << i;
  }
  // Both joints are moved. (The shoulder less often: of its zxy box only the upper abduction bound
  // can be pushed further, the other bounds being at ±180° or just past the −90° gimbal limit.)
  EXPECT_GT(moved_shoulder, p.frames.frames.size() / 20);
  EXPECT_GT(moved_elbow, p.frames.frames.size() / 5);
}

TEST(EvaluateProbes, UniformProbesSpanTheWidenedTrainingRangeAndAllRotations) {
  const Fixture& fx = fixture();
  const ProbeSet& p = probe(fx.probes, "uniform");
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
  for (const Frame& t : fx.train.frames) {
    lo = lo.cwiseMin(t[1]->angles);
    hi = hi.cwiseMax(t[1]->angles);
  }
  Eigen::Vector2d plo = lo, phi = hi;
  double mean_w = 0.0;
  for (const Frame& f : p.frames.frames) {
    const Eigen::Vector2d a = f[1]->angles;
    for (int d = 0; d < 2; ++d) {
      EXPECT_GE(a[d], lo[d] - 40 * kDeg - 1e-12);
      EXPECT_LE(a[d], hi[d] + 40 * kDeg + 1e-12);
      EXPECT_GE(a[d], -3.14159265358979323846 - 1e-12);
      EXPECT_LE(a[d], 3.14159265358979323846 + 1e-12);
    }
    plo = plo.cwiseMin(a);
    phi = phi.cwiseMax(a);
    mean_w += std::abs(f[0]->rotation.normalized().w());
  }
  mean_w /= static_cast<double>(p.frames.frames.size());
  // The probes reach well beyond the training range on both sides of both angles.
  for (int d = 0; d < 2; ++d) {
    EXPECT_LT(plo[d], lo[d] - 30 * kDeg) << d;
    EXPECT_GT(phi[d], std::min(hi[d] + 30 * kDeg, 3.0)) << d;
  }
  // Haar measure: E|w| = 4 / (3π) ≈ 0.4244 (std of the mean ≈ 0.006 with 2000 probes).
  EXPECT_NEAR(mean_w, 4.0 / (3.0 * 3.14159265358979323846), 0.03);
}

// ---- score_limits -------------------------------------------------------------------------

TEST(EvaluateScore, TruthScoredAgainstItselfIsPerfect) {
  const Fixture& fx = fixture();
  const jl::synthetic::SyntheticArm arm;
  const jl::synthetic::ArmTruth truth(arm);
  const auto test_table = arm.sweep(3000, 99);
  const FrameSet test = FrameSet::from_tables({test_table}, FrameSet::joints_of({test_table}));
  const AcceptAll all;
  const auto scores = jl::limits::score_limits({&truth, &all}, test, fx.probes, &truth);
  ASSERT_EQ(scores.size(), 2u);
  EXPECT_EQ(scores[0].name, "ground truth");
  EXPECT_EQ(scores[1].name, "accept-all");

  const auto& s = scores[0];
  EXPECT_EQ(s.held_out, 3000u);
  EXPECT_DOUBLE_EQ(s.held_out_accepted, 1.0);
  ASSERT_TRUE(s.truth.has_value());
  EXPECT_EQ(s.truth->valid + s.truth->invalid, 2000u);
  EXPECT_GT(s.truth->valid, 0u);
  EXPECT_GT(s.truth->invalid, 0u);
  EXPECT_DOUBLE_EQ(s.truth->true_positive_rate, 1.0);
  EXPECT_DOUBLE_EQ(s.truth->true_negative_rate, 1.0);
  EXPECT_DOUBLE_EQ(s.truth->balanced_accuracy, 1.0);
  EXPECT_DOUBLE_EQ(s.truth->iou, 1.0);
  ASSERT_EQ(s.probes.size(), fx.probes.size());
  for (std::size_t i = 0; i < s.probes.size(); ++i) {
    const auto& ps = s.probes[i];
    SCOPED_TRACE(ps.probe);
    EXPECT_EQ(ps.probe, fx.probes[i].name);
    EXPECT_EQ(ps.count, fx.probes[i].frames.frames.size());
    ASSERT_TRUE(ps.truly_invalid.has_value());
    ASSERT_TRUE(ps.truly_invalid_rejected.has_value());
    EXPECT_GT(*ps.truly_invalid, 0u);
    EXPECT_DOUBLE_EQ(*ps.truly_invalid_rejected, 1.0);
    // The truth rejects exactly the truly invalid probes.
    EXPECT_DOUBLE_EQ(ps.rejected, static_cast<double>(*ps.truly_invalid) / static_cast<double>(ps.count));
  }
  // The uniform class's truth counts agree with its probe score.
  EXPECT_EQ(s.truth->invalid, *score_of(s, "uniform").truly_invalid);
  // Extreme probes are beyond the data's box: nearly all are truly invalid.
  EXPECT_GT(score_of(s, "extreme 3°").rejected, 0.9);
}

TEST(EvaluateScore, LimitsAcceptingEverythingRejectNothing) {
  const Fixture& fx = fixture();
  const jl::synthetic::SyntheticArm arm;
  const jl::synthetic::ArmTruth truth(arm);
  const auto test_table = arm.sweep(1000, 98);
  const FrameSet test = FrameSet::from_tables({test_table}, FrameSet::joints_of({test_table}));
  const AcceptAll all;
  const auto with_truth = jl::limits::score_limits({&all}, test, fx.probes, &truth);
  ASSERT_EQ(with_truth.size(), 1u);
  const auto& s = with_truth[0];
  EXPECT_EQ(s.held_out, 1000u);
  EXPECT_DOUBLE_EQ(s.held_out_accepted, 1.0);
  ASSERT_EQ(s.probes.size(), fx.probes.size());
  for (const auto& ps : s.probes) {
    SCOPED_TRACE(ps.probe);
    EXPECT_DOUBLE_EQ(ps.rejected, 0.0);
    ASSERT_TRUE(ps.truly_invalid_rejected.has_value());
    EXPECT_DOUBLE_EQ(*ps.truly_invalid_rejected, 0.0);
  }
  ASSERT_TRUE(s.truth.has_value());
  EXPECT_DOUBLE_EQ(s.truth->true_negative_rate, 0.0);
  EXPECT_DOUBLE_EQ(s.truth->true_positive_rate, 1.0);
  EXPECT_DOUBLE_EQ(s.truth->balanced_accuracy, 0.5);
  EXPECT_GT(s.truth->invalid, 0u);
  // Everything accepted: IoU = |truth| / |all|.
  EXPECT_NEAR(s.truth->iou, static_cast<double>(s.truth->valid) / 2000.0, 1e-12);

  // Without a truth: no truth figures, same rejection.
  const auto plain = jl::limits::score_limits({&all}, test, fx.probes);
  ASSERT_EQ(plain.size(), 1u);
  EXPECT_FALSE(plain[0].truth.has_value());
  for (const auto& ps : plain[0].probes) {
    EXPECT_DOUBLE_EQ(ps.rejected, 0.0);
    EXPECT_FALSE(ps.truly_invalid.has_value());
    EXPECT_FALSE(ps.truly_invalid_rejected.has_value());
  }
}

namespace {

// Learned once: the synthetic subject's 60000-frame sweep, shoulder -> elbow coupled.
struct CoupledFixture {
  jl::io::PoseTable table;
  jl::limits::JointLimitModel model;
};

const CoupledFixture& coupled() {
  static const CoupledFixture f = [] {
    const jl::synthetic::SyntheticArm arm;
    CoupledFixture x{arm.sweep(60000, 5), {}};
    jl::limits::LearnOptions o;
    o.couplings = {{"shoulder", "elbow"}};
    x.model = jl::limits::learn_model({x.table}, o);
    return x;
  }();
  return f;
}

}  // namespace

TEST(EvaluateScore, CouplingRejectsMoreRecombinedProbesThanTheUncoupledModel) {
  const CoupledFixture& cf = coupled();
  ASSERT_EQ(cf.model.couplings().size(), 1u);
  const jl::limits::ModelLimits with("coupled", cf.model);
  const jl::limits::ModelLimits without("uncoupled", cf.model.without_couplings());
  ASSERT_TRUE(without.model().couplings().empty());
  const FrameSet train = FrameSet::from_tables({cf.table}, FrameSet::joints_of({cf.table}));
  const auto box = jl::limits::EulerBoxLimits::fit({cf.table});
  jl::limits::EvaluationOptions o;
  o.uniform_probes = 0;
  o.extreme_probes = 0;
  o.near_margins.clear();
  o.recombined_probes = 1500;
  const auto probes = jl::limits::make_probes(train, box, o);
  const ProbeSet& rec = probe(probes, "recombined");
  ASSERT_EQ(rec.frames.frames.size(), 1500u);

  const jl::synthetic::SyntheticArm arm;
  const jl::synthetic::ArmTruth truth(arm);
  const auto test_table = arm.sweep(3000, 6);
  const FrameSet test = FrameSet::from_tables({test_table}, FrameSet::joints_of({test_table}));
  const auto scores = jl::limits::score_limits({&with, &without}, test, probes, &truth);
  ASSERT_EQ(scores.size(), 2u);
  EXPECT_EQ(scores[0].name, "coupled");
  EXPECT_EQ(scores[1].name, "uncoupled");
  EXPECT_GE(scores[0].held_out_accepted, 0.95);
  EXPECT_GE(scores[1].held_out_accepted, 0.95);
  const auto& rc = score_of(scores[0], "recombined");
  const auto& ru = score_of(scores[1], "recombined");
  ASSERT_TRUE(rc.truly_invalid.has_value());
  EXPECT_EQ(*rc.truly_invalid, *ru.truly_invalid);  // the same probes, the same truth
  ASSERT_GT(*rc.truly_invalid, 20u);
  EXPECT_GT(*rc.truly_invalid_rejected, *ru.truly_invalid_rejected + 0.1)
      << "coupled " << *rc.truly_invalid_rejected << " uncoupled " << *ru.truly_invalid_rejected << " of "
      << *rc.truly_invalid;
  // Hierarchy removes poses, never adds: the coupled model rejects at least what the uncoupled one does.
  EXPECT_GE(rc.rejected, ru.rejected);
  EXPECT_LE(scores[0].held_out_accepted, scores[1].held_out_accepted);
}

// ---- ModelLimits --------------------------------------------------------------------------

TEST(EvaluateModelLimits, AgreesWithTheModelsOwnEvaluation) {
  const CoupledFixture& cf = coupled();
  const jl::limits::ModelLimits limits("learned", cf.model);
  EXPECT_EQ(limits.name(), "learned");
  EXPECT_EQ(limits.model().joints().size(), cf.model.joints().size());
  EXPECT_EQ(limits.model().couplings().size(), cf.model.couplings().size());
  const Fixture& fx = fixture();
  std::size_t valid = 0, invalid = 0, checked = 0;
  for (const ProbeSet& p : fx.probes) {
    for (std::size_t i = 0; i < p.frames.frames.size(); i += 5) {
      Frame f = p.frames.frames[i];
      // Also with one joint unknown, every third frame.
      if (i % 3 == 1) f[i % 2].reset();
      const bool want = cf.model.evaluate(p.frames.joints, f).valid();
      EXPECT_EQ(limits.valid(p.frames.joints, f), want) << p.name << " " << i;
      (want ? valid : invalid) += 1;
      ++checked;
    }
  }
  EXPECT_GT(valid, checked / 20);
  EXPECT_GT(invalid, checked / 20);
  // Joints the model does not know are ignored.
  const std::vector<std::string> names{"wrist", "elbow"};
  const Frame f{JointPose::of_rotation(Eigen::Quaterniond::Identity()), JointPose::of_angles(60 * kDeg, 0.0)};
  EXPECT_EQ(limits.valid(names, f), cf.model.evaluate(names, f).valid());
}

// ---- choose_margin ------------------------------------------------------------------------

namespace {

const std::vector<jl::io::PoseTable>& margin_tables() {
  static const std::vector<jl::io::PoseTable> t = [] {
    const jl::synthetic::SyntheticArm arm;
    return std::vector<jl::io::PoseTable>{arm.sweep(8000, 21), arm.sweep(8000, 22), arm.sweep(8000, 23)};
  }();
  return t;
}

}  // namespace

TEST(EvaluateMargin, CrossValidatedCurveAndChoice) {
  const auto& tables = margin_tables();
  const std::vector<std::string> groups{"a", "b", "c"};
  // Given out of order: the curve is in increasing margin order.
  const std::vector<double> candidates{5.0 * kDeg, 0.0, 2.0 * kDeg};
  const auto c = jl::limits::choose_margin(tables, groups, {}, candidates, 1.0);
  EXPECT_EQ(c.groups, 3u);
  EXPECT_DOUBLE_EQ(c.target, 1.0);
  ASSERT_EQ(c.curve.size(), 3u);
  EXPECT_DOUBLE_EQ(c.curve[0].margin, 0.0);
  EXPECT_DOUBLE_EQ(c.curve[1].margin, 2.0 * kDeg);
  EXPECT_DOUBLE_EQ(c.curve[2].margin, 5.0 * kDeg);
  for (const auto& m : c.curve) {
    EXPECT_EQ(m.cv_frames, 24000u);  // every table held out once
    EXPECT_GT(m.cv_accepted, 0.5);
    EXPECT_LE(m.cv_accepted, 1.0);
  }
  EXPECT_GE(c.curve[1].cv_accepted, c.curve[0].cv_accepted - 0.002);
  EXPECT_GE(c.curve[2].cv_accepted, c.curve[1].cv_accepted - 0.002);
  EXPECT_GT(c.curve[2].cv_accepted, c.curve[0].cv_accepted);
  // Target 1.0: the smallest candidate reaching it, else the largest.
  double want = 5.0 * kDeg;
  for (const auto& m : c.curve) {
    if (m.cv_accepted >= 1.0) {
      want = m.margin;
      break;
    }
  }
  EXPECT_DOUBLE_EQ(c.margin, want);

  // A target only the larger margins reach (taken from the curve itself).
  ASSERT_GT(c.curve[2].cv_accepted, c.curve[0].cv_accepted);
  const double target = 0.5 * (c.curve[0].cv_accepted + std::max(c.curve[1].cv_accepted, c.curve[2].cv_accepted));
  const auto d = jl::limits::choose_margin(tables, groups, {}, candidates, target);
  ASSERT_EQ(d.curve.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(d.curve[i].cv_accepted, c.curve[i].cv_accepted) << i;
  const double expected = c.curve[1].cv_accepted >= target ? 2.0 * kDeg : 5.0 * kDeg;
  EXPECT_DOUBLE_EQ(d.margin, expected);
  EXPECT_DOUBLE_EQ(d.target, target);
  EXPECT_GT(d.margin, 0.0);
}

TEST(EvaluateMargin, OutwardFractionIsTheSmallestThatReachesTheTarget) {
  const auto& tables = margin_tables();
  const std::vector<std::string> groups{"a", "b", "c"};
  const std::vector<double> margins{0.0, 3.0 * kDeg};
  using jl::limits::choose_margin_and_outward;
  // Unreachable: every fraction is tried once, in increasing order, and the largest is kept
  // with its largest margin.
  const auto none = choose_margin_and_outward(tables, groups, {}, margins, {1.0, 0.0, 1.0}, 1.0);
  ASSERT_EQ(none.curve.size(), 4u);
  for (const auto& m : none.curve) EXPECT_LT(m.cv_accepted, 1.0);
  EXPECT_DOUBLE_EQ(none.curve[0].outward, 0.0);
  EXPECT_DOUBLE_EQ(none.curve[1].outward, 0.0);
  EXPECT_DOUBLE_EQ(none.curve[2].outward, 1.0);
  EXPECT_DOUBLE_EQ(none.outward, 1.0);
  EXPECT_DOUBLE_EQ(none.margin, 3.0 * kDeg);
  // The ball grows the set beyond the data and the closing does not: at 3° the ball accepts
  // more of the held-out tables.
  EXPECT_GT(none.curve[3].cv_accepted, none.curve[1].cv_accepted);
  // Without a margin the fraction changes nothing.
  EXPECT_DOUBLE_EQ(none.curve[0].cv_accepted, none.curve[2].cv_accepted);
  // A target the closing reaches at 3°: fraction 0 is chosen and the others are not tried.
  const double target = none.curve[1].cv_accepted;
  ASSERT_GT(target, none.curve[0].cv_accepted);
  const auto some = choose_margin_and_outward(tables, groups, {}, margins, {0.5, 1.0, 0.0}, target);
  ASSERT_EQ(some.curve.size(), 2u);
  EXPECT_DOUBLE_EQ(some.outward, 0.0);
  EXPECT_DOUBLE_EQ(some.margin, 3.0 * kDeg);
  for (const double bad : {-0.5, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW((void)choose_margin_and_outward(tables, groups, {}, margins, {0.0, bad}, 0.9), jl::InvalidInputError);
  }
  EXPECT_THROW((void)choose_margin_and_outward(tables, groups, {}, margins, {}, 0.9), jl::InvalidInputError);
}

TEST(EvaluateMargin, InvalidArgumentsAreErrors) {
  const jl::synthetic::SyntheticArm arm;
  const std::vector<jl::io::PoseTable> tables{arm.sweep(200, 31), arm.sweep(200, 32), arm.sweep(200, 33)};
  const std::vector<double> candidates{0.0, 2.0 * kDeg};
  using jl::limits::choose_margin;
  EXPECT_THROW((void)choose_margin(tables, {"a", "a", "a"}, {}, candidates, 0.99), jl::InvalidInputError);
  EXPECT_THROW((void)choose_margin(tables, {"a", "b"}, {}, candidates, 0.99), jl::InvalidInputError);
  EXPECT_THROW((void)choose_margin(tables, {"a", "b", "c", "d"}, {}, candidates, 0.99), jl::InvalidInputError);
  EXPECT_THROW((void)choose_margin(tables, {"a", "b", "c"}, {}, {}, 0.99), jl::InvalidInputError);
  for (const double t : {0.0, -0.5, 1.0000001, 2.0, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW((void)choose_margin(tables, {"a", "b", "c"}, {}, candidates, t), jl::InvalidInputError) << t;
  }
  EXPECT_THROW((void)choose_margin({}, {}, {}, candidates, 0.99), jl::InvalidInputError);
}

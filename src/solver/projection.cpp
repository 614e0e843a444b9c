#include "jointlimits/solver/projection.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <utility>

#include "centre_index.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/core/parallel.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/rotation/euler.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::solver {
namespace {

using limits::JointPose;

// Angles are periodic (docs/conventions.md: Euler angles in (−π, π]): differences are taken the
// shorter way round, rotation::wrap_angle.
using rotation::wrap_angle;
using detail::CentreIndex;

// Rotation angle for 3 DOF; for angles the Euclidean norm of their wrapped differences (on the
// torus: 179° and −179° are 2° apart).
double distance(const JointPose& a, const JointPose& b) {
  if (a.dof == 3) return rotation::angular_distance(a.rotation, b.rotation);
  double s = 0.0;
  for (int k = 0; k < a.dof; ++k) {
    const double d = wrap_angle(a.angles[k] - b.angles[k]);
    s += d * d;
  }
  return std::sqrt(s);
}

// The geodesic from a to b: slerp for 3 DOF (b's sign aligned with a's), a straight segment
// for angles. What every point needs (the angle, its sine) is computed once, for the
// bisections that evaluate many points of one geodesic; at(t) is Eigen's slerp at t, the same
// arithmetic, normalised.
class Geodesic {
 public:
  Geodesic(const JointPose& a, const JointPose& b) : a_(a), b_(b) {
    if (a.dof != 3) {
      // The shorter way round each angle, in b's representation: from the image of a nearest to b
      // (the same angles as a), so that the path ends at b itself, where its limit was learned
      // (a limit's field is not periodic, and may reach past ±π).
      for (int k = 0; k < a.dof; ++k) a_.angles[k] = b.angles[k] + wrap_angle(a.angles[k] - b.angles[k]);
      return;
    }
    if (a.rotation.dot(b_.rotation) < 0.0) b_.rotation.coeffs() = -b_.rotation.coeffs();
    const double d = std::abs(a.rotation.dot(b_.rotation));
    linear_ = d >= 1.0 - std::numeric_limits<double>::epsilon();
    if (!linear_) {
      theta_ = std::acos(d);
      sin_theta_ = std::sin(theta_);
    }
  }

  [[nodiscard]] JointPose at(double t) const {
    JointPose p = a_;
    if (a_.dof == 3) {
      const double s0 = linear_ ? 1.0 - t : std::sin((1.0 - t) * theta_) / sin_theta_;
      const double s1 = linear_ ? t : std::sin(t * theta_) / sin_theta_;
      p.rotation.coeffs() = (s0 * a_.rotation.coeffs() + s1 * b_.rotation.coeffs()).normalized();
    } else {
      p.angles = (1.0 - t) * a_.angles + t * b_.angles;
    }
    return p;
  }

 private:
  JointPose a_, b_;
  bool linear_ = true;
  double theta_ = 0.0, sin_theta_ = 1.0;
};

// A rotation of non-zero norm with finite components, or finite angles.
bool finite_pose(const JointPose& p, int dof) {
  return dof == 3 ? p.rotation.coeffs().allFinite() && p.rotation.norm() > 1e-12 : p.angles.head(dof).allFinite();
}

void check_pose(const JointPose& p, int dof, const std::string& joint) {
  if (p.dof != dof) {
    throw InvalidInputError("projection: joint '" + joint + "' has " + std::to_string(dof) + " DOF; got a pose with " +
                            std::to_string(p.dof));
  }
  if (!finite_pose(p, dof)) throw InvalidInputError("projection: joint '" + joint + "' has a non-finite or zero pose");
}

}  // namespace

void linearise_projection(const LimitTasks& tasks, std::span<const JointPose> poses, std::span<const JointPose> input,
                          std::vector<Task>& levels) {
  const int n = tasks.dof();
  // The input first, so that `levels` is left as it was when it is refused; `poses` is checked by
  // LimitTasks::linearise.
  if (input.size() != tasks.joints().size()) {
    throw InvalidInputError("projection levels: " + std::to_string(input.size()) + " input poses for " +
                            std::to_string(tasks.joints().size()) + " joints");
  }
  for (std::size_t j = 0; j < input.size(); ++j) {
    if (input[j].dof != tasks.joint_dof(j)) {
      throw InvalidInputError("projection levels: the input pose of joint '" + tasks.joints()[j] + "' has " +
                              std::to_string(input[j].dof) + " DOF, the joint " + std::to_string(tasks.joint_dof(j)));
    }
  }
  tasks.linearise(poses, levels);
  levels.resize(static_cast<std::size_t>(tasks.levels()) + 1);
  Task& data = levels.back();
  data.name = "distance to the input";
  data.kind = TaskKind::kEquality;
  data.jacobian.setZero(n, n);
  data.error.resize(n);
  for (std::size_t j = 0; j < poses.size(); ++j) {
    const int o = tasks.offset(j);
    const int d = tasks.joint_dof(j);
    if (d == 3) {
      const Eigen::Vector3d phi = rotation::log(input[j].rotation.conjugate() * poses[j].rotation);
      data.jacobian.block<3, 3>(o, o) = right_jacobian_inverse(phi);
      data.error.segment<3>(o) = -phi;
    } else {
      data.jacobian.block(o, o, d, d).setIdentity();
      for (int k = 0; k < d; ++k) data.error[o + k] = wrap_angle(input[j].angles[k] - poses[j].angles[k]);
    }
  }
}

struct Projector::Impl {
  ProjectionParams params;
  LimitTasks tasks;
  std::vector<std::unique_ptr<CentreIndex>> centres;  // heap-held: each tree refers to its own cloud
  // Per coupled joint, one per keyframe of its coupling (in the coupling's order); else empty.
  std::vector<std::vector<std::unique_ptr<CentreIndex>>> keyframe_centres;
  std::vector<std::size_t> order;  // joints by level, parents first
  // Per joint without a parent (whose validity is its own limit alone): whether each centre of
  // its index is valid, decided once here, so that the seeds' candidates need no field lookup
  // far from the last one. Empty for the other joints.
  std::vector<std::vector<char>> centre_valid;

  Impl(const limits::JointLimitModel& model, std::vector<std::string> joints, ProjectionParams p)
      : params(p), tasks(model, std::move(joints)) {
    for (std::size_t j = 0; j < tasks.joints().size(); ++j) {
      centres.push_back(std::make_unique<CentreIndex>(tasks.limit(j)));
      keyframe_centres.emplace_back();
      if (const limits::Coupling* c = tasks.coupling(j)) {
        for (const limits::Keyframe& k : c->keyframes()) keyframe_centres.back().push_back(std::make_unique<CentreIndex>(k.limit));
      }
      order.push_back(j);
      centre_valid.emplace_back();
      const CentreIndex& index = *centres.back();
      if (tasks.parent_of(j) < 0 && !index.empty()) {
        const limits::JointLimit& lim = tasks.limit(j);
        for (std::size_t i = 0; i < index.size(); ++i) centre_valid.back().push_back(lim.value(index.centre(i, lim.dof())) >= lim.iso() ? 1 : 0);
      }
    }
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return tasks.level_of(a) < tasks.level_of(b); });
  }

  // Moves joint j of `poses` to a valid pose near its current one (parents already valid).
  // True only when poses[j] is then valid (checked at that very pose); false when no candidate
  // was valid.
  bool seed(std::vector<JointPose>& poses, std::size_t j) const {
    const JointPose start = poses[j];
    // A coupled joint moves alone here: its conditioned limit is made once, at the parent's pose.
    std::optional<limits::ConditionedLimit> conditioned;
    if (tasks.parent_of(j) >= 0) conditioned = tasks.coupling(j)->at(poses[static_cast<std::size_t>(tasks.parent_of(j))]);
    auto valid_at = [&](const JointPose& p) {
      poses[j] = p;
      return conditioned ? tasks.valid(p, j, *conditioned) : tasks.valid(poses, j);
    };
    std::vector<JointPose> candidates;
    const limits::JointLimit& lim = tasks.limit(j);
    if (const limits::Interval* r = lim.as_interval()) {
      // Own interval clamped, then evenly spaced points of it (a conditioned interval child).
      // Inside if some representative a + 2πk of the angle is (the interval may reach past ±π);
      // else the nearer end, the shorter way round.
      JointPose c = start;
      const double a = start.angles[0];
      const double a0 = r->lower + wrap_angle(a - r->lower);  // a's image nearest the lower end
      constexpr double kTurn = 2.0 * std::numbers::pi;
      bool inside = false;
      for (const double image : {a0, a0 + kTurn, a0 - kTurn}) {
        if (!inside && image >= r->lower && image <= r->upper) {
          c.angles[0] = image;
          inside = true;
        }
      }
      if (!inside) c.angles[0] = std::abs(wrap_angle(a - r->lower)) <= std::abs(wrap_angle(a - r->upper)) ? r->lower : r->upper;
      candidates.push_back(c);
      constexpr int kSteps = 64;
      for (int i = 0; i <= kSteps; ++i) {
        JointPose s = start;
        s.angles[0] = r->lower + (r->upper - r->lower) * i / kSteps;
        candidates.push_back(s);
      }
      std::sort(candidates.begin() + 1, candidates.end(),
                [&](const JointPose& a, const JointPose& b) { return distance(a, start) < distance(b, start); });
    } else {
      const CentreIndex& index = *centres[j];
      const auto want = static_cast<std::size_t>(params.seed_candidates);
      // The first `want` valid candidates, in order; with `known`, the validity of the centres
      // `found` (centre_valid: the same decisions, without the lookups).
      const std::vector<char>* known = centre_valid[j].empty() ? nullptr : &centre_valid[j];
      std::vector<std::size_t> found;
      auto keep_valid = [&](std::vector<JointPose>& c, const std::vector<char>* flags) {
        std::size_t kept = 0;
        for (std::size_t i = 0; i < c.size() && kept < want; ++i) {
          if (flags != nullptr ? (*flags)[found[i]] != 0 : valid_at(c[i])) c[kept++] = c[i];
        }
        c.resize(kept);
      };
      // A coupled child: first the centres of the keyframe that holds at the parent's pose
      // (inside its conditioned field where that keyframe dominates the blend), nearest first.
      if (tasks.parent_of(j) >= 0) {
        const limits::Coupling& c = *tasks.coupling(j);
        const limits::Keyframe& k = c.keyframe_at(poses[static_cast<std::size_t>(tasks.parent_of(j))]);
        keyframe_centres[j][static_cast<std::size_t>(&k - c.keyframes().data())]->nearest(start, 4 * want, candidates);
        keep_valid(candidates, nullptr);
      }
      // The joint's own centres are inside its own field (but those the index moved onto the
      // rotations); a coupled child's must satisfy the conditioned limit too: search wider, then
      // everything.
      for (std::size_t k : {want, 8 * want + 24, index.size()}) {
        if (!candidates.empty()) break;
        if (known != nullptr) {
          index.nearest(start, k, candidates, found);
        } else {
          index.nearest(start, k, candidates);
        }
        keep_valid(candidates, known);
        if (k >= index.size()) break;
      }
    }
    // Bisection between the invalid start (t = 0) and each valid candidate (t = 1): a coarse
    // pass for every candidate, the rest of the steps for the nearest crossing only.
    const int coarse = std::min(params.bisection_steps, 8);
    // A candidate's coarse pass stops early once its crossing cannot be nearer than the best one
    // (lo · length ≥ best): it could not be chosen.
    auto bisect = [&](const Geodesic& g, double lo, double hi, int steps, double length, double bound) {
      for (int s = 0; s < steps && lo * length < bound; ++s) {
        const double mid = 0.5 * (lo + hi);
        (valid_at(g.at(mid)) ? hi : lo) = mid;
      }
      return std::pair<double, double>(lo, hi);
    };
    double best = std::numeric_limits<double>::infinity();
    JointPose chosen = start;
    const JointPose* best_c = nullptr;
    double best_length = 0.0;
    std::pair<double, double> best_bracket{0.0, 1.0};
    std::size_t tried = 0;
    for (const JointPose& c : candidates) {
      if (++tried > static_cast<std::size_t>(params.seed_candidates)) break;
      const double length = distance(start, c);
      const Geodesic g(start, c);
      double hi = 1.0;
      // Once a crossing is known, a later candidate is chosen only for a crossing before the best
      // distance, so its geodesic is probed there first. Invalid there, it is passed over: one
      // check instead of the halvings its coarse pass would take to reach that distance. This is
      // not exact: where the geodesic leaves and re-enters the set, a crossing before that
      // distance is lost (the coarse pass would have found it only where its halvings happened
      // to land). Valid there, its coarse pass bisects the part before it, with all its steps.
      if (best < length) {
        const double t = best / length;
        if (!valid_at(g.at(t))) continue;
        hi = t;
      }
      const auto bracket = bisect(g, 0.0, hi, coarse, length, best);
      const double d = bracket.second * length;
      if (d < best && bracket.first * length < best) {
        best = d;
        best_c = &c;
        best_length = length;
        best_bracket = bracket;
      }
    }
    if (best_c != nullptr) {
      const Geodesic g(start, *best_c);
      const auto bracket = bisect(g, best_bracket.first, best_bracket.second, params.bisection_steps - coarse, best_length,
                                  std::numeric_limits<double>::infinity());
      chosen = g.at(bracket.second);
      // A bracket end below 1 is a point of this geodesic found valid (the probe's or a
      // bisection step's, the same pose bit for bit). The end at 1 was checked only as the
      // candidate itself, which g.at(1) can miss by round-off.
      if (!(bracket.second < 1.0) && !valid_at(chosen)) {
        chosen = *best_c;  // the candidate itself is valid
        if (!valid_at(chosen)) best = std::numeric_limits<double>::infinity();
      }
    }
    poses[j] = chosen;
    return std::isfinite(best);
  }

  // The task-priority refinement from a valid seed, pulled towards `input`.
  //
  // Globalisation: the fields' boundaries are curved on the scale of a step, so a linearised
  // step that slides along the boundary ends slightly outside; the next step's active rows pull
  // it back. Outside the primitives' support, though, F and its gradient vanish and nothing
  // pulls back. So a step is accepted only if (a) every joint keeps F ≥ kAlive·iso (inside the
  // support, gradient alive) and (b) it lowers the merit
  //     M = |distance to the input| + kPenalty · Σ_j max(0, iso − F_j) / |∇F_j|,
  // the violation converted to radians by the current gradient norms; otherwise it is halved
  // (up to max_halvings times, starting from the last accepted scale, doubled). The best valid
  // iterate is remembered. If the last iterate is not valid, it is pulled back (pull_back);
  // failing that, the valid point nearest to it on the geodesic from that best valid iterate is
  // found by bisection.
  struct Refinement {
    Outcome outcome = Outcome::kIterationLimit;
    int iterations = 0;
    bool valid = false;        // the refined poses are valid
    bool pulled_back = false;  // the last iterate was invalid and pull_back made it valid
  };

  // An invalid iterate just outside the boundary (a step that slid along it ends outside by its
  // curvature) moved back inside by the limit levels alone: a priority step without the data
  // level (whatever params.rule; with no data level the two rules differ only in how the limit
  // levels are stacked), so every row below the inequality target (violated, or valid but
  // within the target of the boundary) is pushed to it, in the null space of the levels above
  // it, by the damped least-norm change. Up to kPullBacks linearised corrections, none longer
  // than max_step. True when the corrected poses are valid (they are then in `poses`);
  // otherwise `poses` is left as it was. `linearised`: `levels` already holds the limit levels
  // at `poses` (the refinement's last linearisation, when no step followed it).
  bool pull_back(std::vector<JointPose>& poses, std::vector<Task>& levels, bool linearised) const {
    constexpr int kPullBacks = 2;
    const int n = tasks.dof();
    std::vector<JointPose> trial = poses;
    for (int k = 0; k < kPullBacks; ++k) {
      if (k > 0 || !linearised) tasks.linearise(trial, levels);
      levels.resize(static_cast<std::size_t>(tasks.levels()));
      const StepResult step = solver::priority_step(levels, n, params.solver);
      if (step.delta.size() != n || !step.delta.allFinite() || step.delta.norm() > params.solver.max_step) return false;
      tasks.apply(trial, step.delta);
      if (tasks.valid(trial)) {
        poses.swap(trial);
        return true;
      }
    }
    return false;
  }
  Refinement refine(std::vector<JointPose>& poses, std::span<const JointPose> input) const {
    constexpr double kAlive = 0.6;
    constexpr double kPenalty = 2.0;
    const SolverParams& sp = params.solver;
    const int n = tasks.dof();
    const std::size_t joints = poses.size();
    auto distance_to_input = [&](const std::vector<JointPose>& p) {
      double s = 0.0;
      for (std::size_t j = 0; j < joints; ++j) {
        const double d = distance(input[j], p[j]);
        s += d * d;
      }
      return std::sqrt(s);
    };
    std::vector<double> slope(joints, 1.0);  // |∇g| per joint (its steepest row), field units per radian
    // Merit and aliveness of a configuration; +inf when some joint is outside the support. (A
    // coupled joint's conditioned limit is read only when its own limit alone passes the
    // support test, LimitTasks::margin with `alive`: the elbow's own field alone leaves the
    // support in about a fifth of the trials.)
    auto merit = [&](const std::vector<JointPose>& p, bool& valid) {
      double violation = 0.0;
      valid = true;
      for (std::size_t j = 0; j < joints; ++j) {
        const double iso = tasks.limit(j).iso();
        const double g = tasks.margin(p, j, kAlive * iso);
        if (!(g + iso >= kAlive * iso)) {
          valid = false;  // F < kAlive · iso < iso (or not a number)
          return std::numeric_limits<double>::infinity();
        }
        if (g < 0.0) {
          valid = false;
          violation += -g / std::max(slope[j], 1e-9);
        }
      }
      return distance_to_input(p) + kPenalty * violation;
    };
    Refinement out;
    std::vector<Task> levels;
    std::vector<JointPose> trial;
    std::vector<JointPose> best_valid = poses;
    double best_valid_distance = distance_to_input(poses);
    bool valid = true;
    double current = merit(poses, valid);
    bool best_is_valid = valid;
    double scale = 1.0;
    bool linearised = false;  // levels hold the linearisation at poses
    for (int it = 0; it < sp.max_iterations; ++it) {
      linearise_projection(tasks, poses, input, levels);
      linearised = true;
      // Slopes of the joints' rows at the current iterate.
      for (std::size_t l = 0; l + 1 < levels.size(); ++l) {
        for (Eigen::Index r = 0; r < levels[l].jacobian.rows(); ++r) {
          const double g = levels[l].jacobian.row(r).norm();
          for (std::size_t j = 0; j < joints; ++j) {
            if (levels[l].jacobian.row(r).segment(tasks.offset(j), tasks.joint_dof(j)).norm() > 0.0) slope[j] = std::max(g, 1e-9);
          }
        }
      }
      StepResult step = solver::step(levels, n, sp, params.rule);
      if (step.delta.size() != n || !step.delta.allFinite()) {
        out.outcome = Outcome::kInvalidInput;
        break;
      }
      Eigen::VectorXd delta = std::move(step.delta);
      const double norm = delta.norm();
      if (norm > sp.max_step) delta *= sp.max_step / norm;
      if (delta.norm() < sp.step_tolerance) {
        out.outcome = valid ? Outcome::kConverged : Outcome::kConflict;
        break;
      }
      bool taken = false;
      delta *= scale;
      double progress = 0.0;
      for (int h = 0; h <= params.max_halvings; ++h, delta *= 0.5, scale *= 0.5) {
        trial = poses;
        tasks.apply(trial, delta);
        bool trial_valid = false;
        const double m = merit(trial, trial_valid);
        if (m < current) {
          poses.swap(trial);
          linearised = false;
          progress = current - m;
          current = m;
          valid = trial_valid;
          taken = true;
          scale = std::min(1.0, 2.0 * scale);
          break;
        }
      }
      if (!taken) {
        out.outcome = valid ? Outcome::kConverged : Outcome::kConflict;
        break;
      }
      ++out.iterations;
      if (valid) {
        const double d = current;  // a valid iterate's merit is its distance (no penalty term)
        if (d < best_valid_distance || !best_is_valid) {
          best_valid_distance = d;
          best_valid = poses;
          best_is_valid = true;
        }
      }
      if (progress < params.min_progress) {
        out.outcome = valid ? Outcome::kConverged : Outcome::kConflict;
        break;
      }
    }
    out.valid = valid;  // of the last accepted iterate (merit's margins: the rule of tasks.valid)
    if (!out.valid) {
      out.valid = out.pulled_back = pull_back(poses, levels, linearised);
      // The pulled-back pose lies next to the last iterate, which can be farther from the input
      // than the best valid iterate met on the way.
      if (out.pulled_back && best_is_valid && distance_to_input(poses) > best_valid_distance) {
        poses = best_valid;
        out.pulled_back = false;
      }
    }
    if (!out.valid) {
      // Back to the valid set: the valid point nearest to the last iterate on the geodesic from
      // the best valid one (every joint moving together).
      // Bisection to 1e-6 rad of the geodesic's length (at most 30 halvings).
      const std::vector<JointPose> last = poses;
      double length2 = 0.0;
      for (std::size_t j = 0; j < joints; ++j) length2 += std::pow(distance(best_valid[j], last[j]), 2);
      const double ratio = std::sqrt(length2) / 1e-6;
      const int halvings = ratio > 2.0 ? static_cast<int>(std::ceil(std::log2(std::min(ratio, 0x1p30)))) : 1;
      double lo = 0.0, hi = 1.0;  // t = 0: best valid, t = 1: last (invalid)
      std::vector<Geodesic> path;
      path.reserve(joints);
      for (std::size_t j = 0; j < joints; ++j) path.emplace_back(best_valid[j], last[j]);
      std::vector<JointPose> at(joints);
      for (int s = 0; s < halvings; ++s) {
        const double mid = 0.5 * (lo + hi);
        for (std::size_t j = 0; j < joints; ++j) at[j] = path[j].at(mid);
        (tasks.valid(at) ? lo : hi) = mid;
      }
      for (std::size_t j = 0; j < joints; ++j) poses[j] = path[j].at(lo);
      out.valid = tasks.valid(poses);
      if (!out.valid) {
        poses = best_valid;
        out.valid = best_is_valid;
      }
    }
    return out;
  }
};

Projector::Projector(const limits::JointLimitModel& model, std::vector<std::string> joints, ProjectionParams params) {
  if (params.seed_candidates < 1) throw InvalidInputError("projection: seed candidates must be ≥ 1");
  if (params.bisection_steps < 1) throw InvalidInputError("projection: bisection steps must be ≥ 1");
  if (!(params.min_progress >= 0.0)) throw InvalidInputError("projection: the minimum progress must be ≥ 0");
  if (params.max_halvings < 0 || params.max_halvings > 60) {
    throw InvalidInputError("projection: the line search's halvings must be in [0, 60]");
  }
  impl_ = std::make_unique<Impl>(model, std::move(joints), params);
}
Projector::~Projector() = default;
Projector::Projector(Projector&&) noexcept = default;
Projector& Projector::operator=(Projector&&) noexcept = default;

const std::vector<std::string>& Projector::joints() const { return impl_->tasks.joints(); }
const LimitTasks& Projector::tasks() const { return impl_->tasks; }

FrameProjection Projector::project(std::span<const JointPose> poses) const {
  const Impl& m = *impl_;
  const LimitTasks& tasks = m.tasks;
  if (poses.size() != tasks.joints().size()) {
    throw InvalidInputError("projection: " + std::to_string(poses.size()) + " poses for " +
                            std::to_string(tasks.joints().size()) + " joints");
  }
  std::vector<JointPose> input(poses.begin(), poses.end());
  for (std::size_t j = 0; j < input.size(); ++j) {
    check_pose(input[j], tasks.joint_dof(j), tasks.joints()[j]);
    if (input[j].dof == 3) input[j].rotation.normalize();
  }
  FrameProjection out;
  out.moved.assign(input.size(), 0.0);
  // Seeds, parents first. A joint's validity depends on itself and its parent only, so each
  // joint is checked once, after its parent has its final pose: with no joint seeded these are
  // the checks of the input, and a successful seed leaves its joint valid (seed()), so the seeds
  // are valid together exactly when every one of them succeeded.
  std::vector<JointPose> seed = input;
  bool seed_valid = true;
  for (std::size_t j : m.order) {
    if (tasks.valid(seed, j)) continue;
    out.seeded = true;
    seed_valid = m.seed(seed, j) && seed_valid;
  }
  if (!out.seeded) {
    out.poses.assign(poses.begin(), poses.end());
    out.was_valid = out.made_valid = true;
    return out;
  }
  auto total = [&](const std::vector<JointPose>& p) {
    double s = 0.0;
    for (std::size_t j = 0; j < p.size(); ++j) s += distance(input[j], p[j]);
    return s;
  };
  std::vector<JointPose> result = seed_valid ? seed : input;
  if (m.params.refine) {
    std::vector<JointPose> refined = seed_valid ? seed : input;
    const Impl::Refinement r = m.refine(refined, input);
    out.outcome = r.outcome;
    out.iterations = r.iterations;
    if (r.valid && (!seed_valid || total(refined) <= total(seed))) {
      result = std::move(refined);
      out.refined = true;
      out.pulled_back = r.pulled_back;
    }
  }
  out.made_valid = out.refined || seed_valid;
  if (!out.made_valid) result = input;
  for (std::size_t j = 0; j < result.size(); ++j) out.moved[j] = distance(input[j], result[j]);
  out.poses = std::move(result);
  return out;
}

namespace {

// The frames with some known joint (mask ≠ 0), along a Morton curve over the first known joint's
// field coordinates (JointPose::point: the embedded rotation in the unit ball, or the angles
// wrapped to (−π, π] and divided by π), 10 bits per axis; ties in frame order.
std::vector<std::size_t> locality_order(const io::PoseTable& table, const std::vector<std::size_t>& cols,
                                        const std::vector<std::uint64_t>& mask) {
  std::vector<std::pair<std::uint32_t, std::size_t>> keyed;
  keyed.reserve(mask.size());
  for (std::size_t f = 0; f < mask.size(); ++f) {
    if (mask[f] == 0) continue;
    const auto k = static_cast<std::size_t>(std::countr_zero(mask[f]));
    const io::PoseColumn& col = table.joints[cols[k]];
    const JointPose pose = limits::pose_at(col, static_cast<Eigen::Index>(f));
    // A pose that is not one (zero or not finite) goes first; its projection reports it.
    const bool finite = finite_pose(pose, col.dof);
    Eigen::Vector3d x = finite ? pose.point() : Eigen::Vector3d::Constant(-1.0);
    if (finite && col.dof != 3) {
      for (int a = 0; a < col.dof; ++a) x[a] = wrap_angle(x[a]) / std::numbers::pi;
    }
    std::uint32_t cell[3];
    for (int a = 0; a < 3; ++a) {
      const double u = std::clamp(0.5 * (x[a] + 1.0), 0.0, 1.0);
      cell[a] = std::min<std::uint32_t>(1023, static_cast<std::uint32_t>(u * 1024.0));
    }
    std::uint32_t key = 0;
    for (int bit = 9; bit >= 0; --bit) {
      for (int a = 0; a < 3; ++a) key = (key << 1) | ((cell[a] >> bit) & 1U);
    }
    keyed.emplace_back(key, f);
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::size_t> out;
  out.reserve(keyed.size());
  for (const auto& [key, f] : keyed) out.push_back(f);
  return out;
}

}  // namespace

TableProjection project_table(const limits::JointLimitModel& model, const io::PoseTable& table, const ProjectionParams& params,
                              unsigned threads) {
  TableProjection out;
  out.table = table;
  std::vector<std::size_t> cols;  // table columns the model knows
  for (std::size_t c = 0; c < table.joints.size(); ++c) {
    const io::PoseColumn& col = table.joints[c];
    if (limits::limit_for(model, col) == nullptr) {
      out.ignored.push_back(col.joint);
      continue;
    }
    cols.push_back(c);
    out.joints.push_back(col.joint);
  }
  if (cols.empty()) throw InvalidInputError("projection: no joint of the pose table is in the model");
  const auto frames = static_cast<Eigen::Index>(table.frames());
  out.moved.setConstant(static_cast<Eigen::Index>(cols.size()), frames, std::numeric_limits<double>::quiet_NaN());
  out.frames.resize(static_cast<std::size_t>(frames));
  // One projector per pattern of known joints (usually one: every joint known everywhere).
  std::vector<std::uint64_t> mask(static_cast<std::size_t>(frames), 0);
  std::map<std::uint64_t, std::unique_ptr<Projector>> projectors;
  if (cols.size() > 64) throw InvalidInputError("projection: more than 64 joints in one table");
  for (Eigen::Index f = 0; f < frames; ++f) {
    std::uint64_t m = 0;
    for (std::size_t k = 0; k < cols.size(); ++k) {
      if (table.joints[cols[k]].known(f)) m |= std::uint64_t{1} << k;
    }
    mask[static_cast<std::size_t>(f)] = m;
    if (m != 0 && projectors.find(m) == projectors.end()) {
      std::vector<std::string> names;
      for (std::size_t k = 0; k < cols.size(); ++k) {
        if ((m >> k) & 1) names.push_back(out.joints[k]);
      }
      projectors.emplace(m, std::make_unique<Projector>(model, std::move(names), params));
    }
  }
  const std::vector<std::size_t> order = locality_order(table, cols, mask);
  constexpr std::size_t kChunk = 64;
  out.threads = parallel::workers(order.size(), kChunk, threads);
  parallel::parallel_for(order.size(), [&](std::size_t begin, std::size_t end) {
    std::vector<JointPose> poses;
    std::vector<std::size_t> which;
    for (std::size_t i = begin; i < end; ++i) {
      const std::size_t f = order[i];
      const std::uint64_t m = mask[f];
      poses.clear();
      which.clear();
      for (std::size_t k = 0; k < cols.size(); ++k) {
        if (!((m >> k) & 1)) continue;
        poses.push_back(limits::pose_at(table.joints[cols[k]], static_cast<Eigen::Index>(f)));
        which.push_back(k);
      }
      FrameProjection p = projectors.at(m)->project(poses);
      for (std::size_t w = 0; w < which.size(); ++w) {
        const std::size_t k = which[w];
        io::PoseColumn& col = out.table.joints[cols[k]];
        const auto fi = static_cast<Eigen::Index>(f);
        if (!p.was_valid) {
          if (col.dof == 3) {
            Eigen::Quaterniond q = p.poses[w].rotation;
            // Keep the input's sign convention (q and −q are one rotation).
            if (q.dot(table.joints[cols[k]].quaternion(fi)) < 0.0) q.coeffs() = -q.coeffs();
            col.values.col(fi) = rotation::to_wxyz(q);
          } else {
            col.values.col(fi) = p.poses[w].angles.head(col.dof);
          }
        }
        out.moved(static_cast<Eigen::Index>(k), fi) = p.moved[w];
      }
      p.poses.clear();
      out.frames[f] = std::move(p);
    }
  }, kChunk, threads);
  return out;
}

}  // namespace jointlimits::solver

// Tests of the joint-limit tasks (solver/limit_tasks.hpp) and the projection onto the valid set
// (solver/projection.hpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

#include <nlopt.hpp>

#include "jointlimits/core/error.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/solver/limit_tasks.hpp"
#include "jointlimits/solver/projection.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/testing/numerical.hpp"
#include "jointlimits/testing/models.hpp"

namespace jl = jointlimits;
using jl::limits::JointPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

const jl::limits::JointLimitModel& arm_model() { return *jl::testing::synthetic_arm_model(); }

const std::vector<std::string> kArm{"shoulder", "elbow"};

// The projector of the arm that returns the seeds, without the refinement.
jl::solver::Projector seed_only_projector() {
  jl::solver::ProjectionParams p;
  p.refine = false;
  return jl::solver::Projector(arm_model(), kArm, p);
}

std::vector<JointPose> random_arm(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  return {JointPose::of_rotation(jl::testing::random_rotation(rng)), JointPose::of_angles(-1.0 + 4.2 * u(rng), -2.2 + 4.3 * u(rng))};
}

// The rotation angle for 3 DOF; for angles the norm of their differences the shorter way round.
double move_of(const JointPose& a, const JointPose& b) {
  if (a.dof == 3) return jl::rotation::angular_distance(a.rotation, b.rotation);
  double s = 0.0;
  for (int k = 0; k < a.dof; ++k) {
    const double d = std::fmod(std::abs(a.angles[k] - b.angles[k]), 2.0 * M_PI);
    s += std::pow(std::min(d, 2.0 * M_PI - d), 2);
  }
  return std::sqrt(s);
}

}  // namespace

TEST(LimitTasks, LevelsFollowTheHierarchyAndTheLayoutIsContiguous) {
  const jl::solver::LimitTasks t(arm_model(), {"elbow", "shoulder"});
  EXPECT_EQ(t.dof(), 5);
  EXPECT_EQ(t.levels(), 2);
  EXPECT_EQ(t.level_of(0), 1);  // elbow below its parent
  EXPECT_EQ(t.level_of(1), 0);
  EXPECT_EQ(t.parent_of(0), 1);
  EXPECT_EQ(t.offset(0), 0);
  EXPECT_EQ(t.offset(1), 2);
  // Without its parent, the elbow is a top-level joint with its own limit only.
  const jl::solver::LimitTasks alone(arm_model(), {"elbow"});
  EXPECT_EQ(alone.levels(), 1);
  EXPECT_EQ(alone.parent_of(0), -1);
  EXPECT_THROW(jl::solver::LimitTasks(arm_model(), {"knee"}), jl::InvalidInputError);
  EXPECT_THROW(jl::solver::LimitTasks(arm_model(), {"elbow", "elbow"}), jl::InvalidInputError);
  EXPECT_THROW(jl::solver::LimitTasks(arm_model(), {}), jl::InvalidInputError);
}

// margin(poses, j, alive): the margin itself wherever the own limit passes the test g + iso ≥
// alive; otherwise the own limit's g, the conditioned limit unread. Either way the test on the
// result decides as the test on the margin does (the refinement's merit relies on it).
TEST(LimitTasks, AMarginForASupportTestDecidesAsTheMarginDoes) {
  const jl::solver::LimitTasks t(arm_model(), kArm);
  std::mt19937_64 rng(11);
  const double iso = t.limit(1).iso();
  int exact = 0, own_only = 0;
  for (int i = 0; i < 3000; ++i) {
    const std::vector<JointPose> p = random_arm(rng);
    for (std::size_t j = 0; j < 2; ++j) {
      const double m = t.margin(p, j);
      const double own = t.limit(j).value(p[j]) - iso;
      for (const double alive : {0.6 * iso, iso, 0.0}) {
        const double f = t.margin(p, j, alive);
        EXPECT_EQ(f + iso >= alive, m + iso >= alive) << i << " " << j << " " << alive;
        if (j == 0 || own + iso >= alive) {
          EXPECT_EQ(f, m) << i << " " << j << " " << alive;  // bit for bit
          ++exact;
        } else {
          EXPECT_EQ(f, own) << i << " " << alive;
          EXPECT_LE(m, f) << i << " " << alive;
          ++own_only;
        }
      }
    }
  }
  EXPECT_GT(exact, 1000);
  EXPECT_GT(own_only, 1000);
}

TEST(LimitTasks, JacobiansMatchFiniteDifferencesOnTheManifold) {
  const jl::solver::LimitTasks t(arm_model(), kArm);
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(7);
  int checked = 0, parent_coupled = 0;
  for (int i = 0; i < 150; ++i) {
    const auto s = arm.sample_valid(rng);
    std::vector<JointPose> p{JointPose::of_rotation(s.shoulder), JointPose::of_angles(s.elbow[0], s.elbow[1])};
    std::vector<jl::solver::Task> levels;
    t.linearise(p, levels);
    ASSERT_EQ(levels.size(), 2u);
    ASSERT_EQ(levels[0].jacobian.rows(), 1);
    ASSERT_EQ(levels[1].jacobian.rows(), 2);
    for (const auto& l : levels) EXPECT_EQ(l.kind, jl::solver::TaskKind::kInequality);
    // Central differences of g along each tangent column, through apply().
    const double h = 1e-7;
    for (int c = 0; c < t.dof(); ++c) {
      Eigen::VectorXd d = Eigen::VectorXd::Zero(t.dof());
      d[c] = h;
      std::vector<JointPose> plus = p, minus = p;
      t.apply(plus, d);
      t.apply(minus, -d);
      std::vector<jl::solver::Task> lp, lm;
      t.linearise(plus, lp);
      t.linearise(minus, lm);
      for (std::size_t l = 0; l < levels.size(); ++l) {
        const Eigen::VectorXd fd = (lp[l].error - lm[l].error) / (2 * h);
        const double scale = 1.0 + levels[l].jacobian.col(c).norm();
        EXPECT_NEAR((levels[l].jacobian.col(c) - fd).norm() / scale, 0.0, 1e-4) << "pose " << i << " level " << l << " column " << c;
      }
    }
    if (levels[1].jacobian.block(1, 2, 1, 3).norm() > 0.0) ++parent_coupled;
    ++checked;
  }
  EXPECT_EQ(checked, 150);
  // The conditioned row depends on the shoulder where keyframes blend.
  EXPECT_GT(parent_coupled, 10);
}

TEST(LimitTasks, RightJacobianInverseMatchesFiniteDifferencesOfTheLog) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Quaterniond q0 = jl::testing::random_rotation(rng), q = jl::testing::random_rotation(rng);
    const Eigen::Vector3d phi = jl::rotation::log(q0.conjugate() * q);
    if (phi.norm() > 3.0) continue;  // the log's cut at π
    const Eigen::Matrix3d j = jl::solver::right_jacobian_inverse(phi);
    for (int c = 0; c < 3; ++c) {
      const double h = 1e-6;
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[c] = h;
      const Eigen::Vector3d fd = (jl::rotation::log(q0.conjugate() * jl::rotation::plus(q, d)) -
                                  jl::rotation::log(q0.conjugate() * jl::rotation::plus(q, -d))) / (2 * h);
      EXPECT_NEAR((j.col(c) - fd).norm(), 0.0, 1e-5) << i;
    }
  }
  EXPECT_NEAR((jl::solver::right_jacobian_inverse(Eigen::Vector3d::Zero()) - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-15);
}

// The refinement's levels (solver::linearise_projection): the limit levels as LimitTasks gives
// them, then a data level whose Jacobian is the first-order change of the residual r(θ) =
// (log(q_in⁻¹ q), wrapped angle differences) under the joints' increments (finite differences on
// the manifold), with error −r, so that J Δθ = e asks for r(θ ⊕ Δθ) = 0 to first order.
TEST(Projection, TheRefinementsDataLevelIsTheLinearisedResidualToTheInput) {
  const jl::solver::LimitTasks tasks(arm_model(), kArm);
  std::mt19937_64 rng(17);
  auto residual = [&](const std::vector<JointPose>& p, const std::vector<JointPose>& in) {
    Eigen::VectorXd r(tasks.dof());
    r.head<3>() = jl::rotation::log(in[0].rotation.conjugate() * p[0].rotation);
    for (int k = 0; k < 2; ++k) r[3 + k] = jl::rotation::wrap_angle(p[1].angles[k] - in[1].angles[k]);
    return r;
  };
  for (int i = 0; i < 50; ++i) {
    const std::vector<JointPose> poses = random_arm(rng);
    std::vector<JointPose> input = random_arm(rng);
    // The input near the pose: the rotation within 0.7 rad (away from the log's cut at π), each
    // angle within 1.5 rad (its difference away from the wrap at ±π).
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    input[0].rotation = jl::rotation::plus(poses[0].rotation, 0.4 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
    input[1].angles.head<2>() = poses[1].angles.head<2>() + 1.5 * Eigen::Vector2d(u(rng), u(rng));
    std::vector<jl::solver::Task> levels, limits;
    jl::solver::linearise_projection(tasks, poses, input, levels);
    tasks.linearise(poses, limits);
    ASSERT_EQ(levels.size(), static_cast<std::size_t>(tasks.levels()) + 1);
    for (int l = 0; l < tasks.levels(); ++l) {
      EXPECT_EQ(levels[static_cast<std::size_t>(l)].jacobian, limits[static_cast<std::size_t>(l)].jacobian);
      EXPECT_EQ(levels[static_cast<std::size_t>(l)].error, limits[static_cast<std::size_t>(l)].error);
    }
    const jl::solver::Task& data = levels.back();
    EXPECT_EQ(data.kind, jl::solver::TaskKind::kEquality);
    const Eigen::VectorXd r = residual(poses, input);
    EXPECT_NEAR((data.error + r).norm(), 0.0, 1e-12) << i;
    for (int c = 0; c < tasks.dof(); ++c) {
      const double h = 1e-6;
      Eigen::VectorXd d = Eigen::VectorXd::Zero(tasks.dof());
      d[c] = h;
      std::vector<JointPose> up = poses, down = poses;
      tasks.apply(up, d);
      tasks.apply(down, -d);
      const Eigen::VectorXd fd = (residual(up, input) - residual(down, input)) / (2 * h);
      EXPECT_NEAR((data.jacobian.col(c) - fd).norm(), 0.0, 1e-5) << i << " column " << c;
    }
  }
  // Mismatched input: an error, not an out-of-range read, and the levels left as they were.
  const std::vector<JointPose> poses = random_arm(rng);
  std::vector<jl::solver::Task> levels;
  jl::solver::linearise_projection(tasks, poses, random_arm(rng), levels);
  const std::vector<jl::solver::Task> before = levels;
  EXPECT_THROW(jl::solver::linearise_projection(tasks, poses, std::vector<JointPose>{poses[0]}, levels), jl::InvalidInputError);
  EXPECT_THROW(jl::solver::linearise_projection(tasks, poses, std::vector<JointPose>{poses[0], poses[0]}, levels), jl::InvalidInputError);
  ASSERT_EQ(levels.size(), before.size());
  for (std::size_t l = 0; l < levels.size(); ++l) {
    EXPECT_EQ(levels[l].jacobian, before[l].jacobian);
    EXPECT_EQ(levels[l].error, before[l].error);
  }
}

TEST(Projection, ValidPosesComeBackUnchangedBitForBit) {
  const jl::solver::Projector proj(arm_model(), kArm);
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(11);
  int valid = 0;
  for (int i = 0; i < 200; ++i) {
    const auto s = arm.sample_valid(rng);
    const std::vector<JointPose> p{JointPose::of_rotation(s.shoulder), JointPose::of_angles(s.elbow[0], s.elbow[1])};
    if (!proj.tasks().valid(p)) continue;
    ++valid;
    const auto r = proj.project(p);
    EXPECT_TRUE(r.was_valid && r.made_valid);
    EXPECT_EQ(r.poses[0].rotation.coeffs(), p[0].rotation.coeffs());
    EXPECT_EQ(r.poses[1].angles, p[1].angles);
    EXPECT_EQ(r.moved[0], 0.0);
    EXPECT_EQ(r.moved[1], 0.0);
  }
  EXPECT_GT(valid, 150);
}

TEST(Projection, EveryUniformRandomPoseBecomesValidAndTheModelAgrees) {
  const jl::solver::Projector proj(arm_model(), kArm);
  std::mt19937_64 rng(12);
  int invalid = 0, made = 0;
  for (int i = 0; i < 400; ++i) {
    const auto p = random_arm(rng);
    const auto r = proj.project(p);
    ASSERT_EQ(r.poses.size(), 2u);
    if (r.was_valid) continue;
    ++invalid;
    made += r.made_valid ? 1 : 0;
    // Validity as the model itself judges it (own and conditioned limits).
    const std::vector<std::optional<JointPose>> frame{r.poses[0], r.poses[1]};
    EXPECT_EQ(arm_model().evaluate(kArm, frame).valid(), r.made_valid) << i;
    for (std::size_t j = 0; j < 2; ++j) {
      EXPECT_NEAR(r.moved[j], move_of(p[j], r.poses[j]), 1e-9);
      EXPECT_TRUE(std::isfinite(r.moved[j]));
    }
  }
  EXPECT_GT(invalid, 300);
  EXPECT_EQ(made, invalid);
}

// A joint without a parent has the validity of its centres decided once, when the projector is
// made (the seeds' candidates then need no lookup). A centre is valid in its own field, except
// where the index had to move it: a voxel whose centre lies outside the unit ball of (qx, qy, qz)
// is indexed at the nearest rotation, here 0.15 away, where its own primitive gives F = 4 < iso.
// Poses near it must be seeded from the other voxel; taking the moved centre as a valid
// candidate would make the seed bisect towards it and fail.
TEST(Projection, SeedsPassOverCentresThatAreNotValidInTheirOwnField) {
  jl::field::Voxel<3> outside, inside;
  outside.center = Eigen::Vector3d(0.0, 0.0, 1.15);
  inside.center = Eigen::Vector3d(0.3, 0.0, 0.0);
  outside.width = inside.width = 0.2;
  jl::limits::JointLimitModel model;
  model.add(jl::limits::JointLimit::quaternion_field("shoulder", jl::field::Field3({outside, inside}, jl::field::FieldParams{})));
  const jl::limits::JointLimit& lim = model.at("shoulder");
  ASSERT_LT(lim.value(JointPose::of_rotation(jl::rotation::unembed(Eigen::Vector3d(0.0, 0.0, 1.0)))), lim.iso());
  const jl::solver::Projector proj(model, {"shoulder"});
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) {
    // Turns of 160–180° about axes within about 10° of z: nearest to the moved centre.
    const Eigen::Vector3d axis = Eigen::Vector3d(0.15 * u(rng), 0.15 * u(rng), 1.0).normalized();
    const double angle = (170.0 + 10.0 * u(rng)) * kDeg;
    const std::vector<JointPose> p{JointPose::of_rotation(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)))};
    const auto r = proj.project(p);
    ASSERT_FALSE(r.was_valid) << i;
    ASSERT_TRUE(r.made_valid) << i;
    EXPECT_TRUE(r.seeded) << i;
    EXPECT_GE(lim.value(r.poses[0]), lim.iso()) << i;
  }
}

// Angles are periodic: an elbow flexed past 180° (written as a negative angle, in (−π, π]) is
// brought back the shorter way round, over the seam, to the top of its range, not across the
// whole range to its bottom.
TEST(Projection, AnglesMoveTheShorterWayRound) {
  const jl::solver::Projector proj(arm_model(), kArm);
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(31);
  double lowest = 1e300;
  jl::synthetic::ArmPose top = arm.sample_valid(rng);
  for (int i = 0; i < 4000; ++i) {
    const jl::synthetic::ArmPose a = arm.sample_valid(rng);
    lowest = std::min(lowest, a.elbow[0]);
    if (a.elbow[0] > top.elbow[0]) top = a;
  }
  const double past = std::max(40.0 * M_PI / 180.0, 190.0 * M_PI / 180.0 - top.elbow[0]);  // beyond 180°
  const double flexion = top.elbow[0] + past - 2.0 * M_PI;                              // the same angle, < −π + …
  ASSERT_LT(flexion, 0.0);
  const std::vector<JointPose> in{JointPose::of_rotation(top.shoulder), JointPose::of_angles(flexion, top.elbow[1])};
  const auto r = proj.project(in);
  ASSERT_FALSE(r.was_valid);
  ASSERT_TRUE(r.made_valid);
  EXPECT_LT(r.moved[0], 5.0 * M_PI / 180.0);  // the shoulder was valid (the refinement may move both)
  EXPECT_LE(r.moved[1], past + 1e-6);
  EXPECT_NEAR(r.moved[1], move_of(in[1], r.poses[1]), 1e-9);
  EXPECT_GT(r.poses[1].angles[0], top.elbow[0] - 15.0 * M_PI / 180.0);  // near the top of the range
  EXPECT_LT(r.moved[1] + 30.0 * M_PI / 180.0, lowest - flexion);     // far less than the straight way
  for (int k = 0; k < 2; ++k) {
    EXPECT_GT(r.poses[1].angles[k], -M_PI);
    EXPECT_LE(r.poses[1].angles[k], M_PI);
  }
}

// An interval that reaches past π (a data range widened by a margin) holds an angle when one
// of its representatives lies inside: −3.1 rad is 3.18 rad, inside [2.0, 3.3], so it does not
// move; one just outside goes to the nearer end the shorter way round.
TEST(Projection, AnIntervalPastPiHoldsTheAngleAnyRepresentativeOfItIsIn) {
  jl::limits::JointLimitModel model;
  model.add(jl::limits::JointLimit::interval("knee", jl::rotation::EulerSequence::parse("x"), {2.0, 3.3}));
  const jl::solver::Projector proj(model, {"knee"});
  const auto in = proj.project(std::vector<JointPose>{JointPose::of_angle(-3.1)});
  ASSERT_FALSE(in.was_valid);  // the field is not periodic: −3.1 itself is outside
  ASSERT_TRUE(in.made_valid);
  EXPECT_LT(in.moved[0], 1e-9);
  EXPECT_NEAR(in.poses[0].angles[0], -3.1 + 2.0 * M_PI, 1e-9);
  const auto out = proj.project(std::vector<JointPose>{JointPose::of_angle(-2.5)});  // 3.78: 0.48 past 3.3
  ASSERT_TRUE(out.made_valid);
  EXPECT_NEAR(out.moved[0], -2.5 + 2.0 * M_PI - 3.3, 1e-6);
  const auto low = proj.project(std::vector<JointPose>{JointPose::of_angle(1.5)});  // 0.5 below 2.0
  ASSERT_TRUE(low.made_valid);
  EXPECT_NEAR(low.moved[0], 0.5, 1e-6);
}

TEST(Projection, RefinementLandsCloserThanTheSeedAndOnTheBoundary) {
  const jl::solver::Projector refined(arm_model(), kArm), seeds = seed_only_projector();
  std::mt19937_64 rng(13);
  double sum_refined = 0.0, sum_seed = 0.0;
  int n = 0, kept = 0;
  for (int i = 0; i < 200; ++i) {
    const auto p = random_arm(rng);
    const auto a = refined.project(p);
    const auto b = seeds.project(p);
    if (a.was_valid) continue;
    ASSERT_TRUE(a.made_valid && b.made_valid);
    const double ma = a.moved[0] + a.moved[1], mb = b.moved[0] + b.moved[1];
    EXPECT_LE(ma, mb + 1e-12) << i;  // never farther than the seed
    sum_refined += ma;
    sum_seed += mb;
    kept += a.refined ? 1 : 0;
    ++n;
  }
  ASSERT_GT(n, 100);
  std::printf("[ refined %.3f rad against seeds %.3f rad over %d poses; %d refinements kept ]\n", sum_refined, sum_seed, n, kept);
  // Far from the valid set the seed is already close to a local optimum: the solver shortens
  // the moves a little (measured 0.3–1 %, docs/solver.md); it must never lengthen them.
  EXPECT_LT(sum_refined, sum_seed);
  EXPECT_GT(kept, n / 2);
}

// A refinement whose last iterate ends just outside the curved boundary is pulled back by the
// limit levels alone. Far from the valid set this is common; the outputs that come from it are
// valid under an independent check of the model's rule and, in sum, nearer than the seeds.
TEST(Projection, AnInvalidLastIterateIsPulledBackInside) {
  const jl::solver::Projector refined(arm_model(), kArm), seeds = seed_only_projector();
  const jl::solver::LimitTasks rule(arm_model(), kArm);
  std::mt19937_64 rng(29);
  int pulled = 0, n = 0;
  double sum_pulled = 0.0, sum_seed = 0.0;
  for (int i = 0; i < 400; ++i) {
    const auto p = random_arm(rng);
    const auto a = refined.project(p);
    if (a.was_valid) continue;
    ++n;
    if (!a.pulled_back) continue;
    ++pulled;
    EXPECT_TRUE(a.refined) << i;  // pulled_back describes the output
    EXPECT_TRUE(a.made_valid) << i;
    EXPECT_TRUE(rule.valid(a.poses)) << i;
    const auto b = seeds.project(p);
    ASSERT_TRUE(b.made_valid) << i;
    sum_pulled += a.moved[0] + a.moved[1];
    sum_seed += b.moved[0] + b.moved[1];
  }
  std::printf("[ %d of %d outputs pulled back; their moves %.4f rad against the seeds' %.4f ]\n", pulled, n, sum_pulled, sum_seed);
  EXPECT_GT(pulled, n / 10);
  EXPECT_LT(sum_pulled, sum_seed);
}

// Against NLopt's SLSQP on the same problem: minimise |δ|² + |a − a₀|² over the shoulder
// q = q₀ ⊗ exp(δ) and the elbow angles a, subject to the shoulder's limit, the elbow's own and
// its conditioned limit (each F − iso ≥ the projection's target), started from the same seed.
// Both find local optima; they must agree on most poses, and ours may not be clearly worse.
TEST(Projection, MatchesSlsqpOnTheWholeArm) {
  const jl::solver::ProjectionParams params;
  const jl::solver::Projector proj(arm_model(), kArm, params);
  const jl::solver::Projector seeds = seed_only_projector();  // the same params, without the refinement
  const jl::solver::LimitTasks& tasks = proj.tasks();
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-30.0, 30.0);
  int compared = 0, agreed = 0;
  std::vector<double> excess;  // ours − SLSQP's displacement, degrees
  struct Data {
    const jl::solver::LimitTasks* tasks;
    Eigen::Quaterniond q0;
    Eigen::Vector2d a0;
    double target;
    int row;  // 0: shoulder, 1: elbow own, 2: elbow conditioned
  };
  auto poses_at = [](const Data& d, const std::vector<double>& x) {
    return std::vector<JointPose>{JointPose::of_rotation(jl::rotation::plus(d.q0, Eigen::Vector3d(x[0], x[1], x[2]))),
                                  JointPose::of_angles(x[3], x[4])};
  };
  for (int i = 0; i < 200 && compared < 30; ++i) {
    // Valid poses pushed by up to 30° per angle: near the boundary, where projections are local.
    const auto s = arm.sample_valid(rng);
    const Eigen::Quaterniond q0 = jl::rotation::plus(s.shoulder, Eigen::Vector3d(u(rng), u(rng), u(rng)) * kDeg);
    const std::vector<JointPose> p{JointPose::of_rotation(q0), JointPose::of_angles(s.elbow[0] + u(rng) * kDeg, s.elbow[1] + u(rng) * kDeg)};
    if (tasks.valid(p)) continue;
    const auto r = proj.project(p);
    const auto sd = seeds.project(p);
    ASSERT_TRUE(r.made_valid && sd.made_valid) << i;
    nlopt::opt opt(nlopt::LD_SLSQP, 5);
    Data base{&tasks, q0, p[1].angles, params.solver.inequality_target, 0};
    opt.set_min_objective(
        [](const std::vector<double>& x, std::vector<double>& g, void* data) {
          const auto* d = static_cast<const Data*>(data);
          double f = 0.0;
          for (int k = 0; k < 5; ++k) {
            const double v = k < 3 ? x[static_cast<std::size_t>(k)] : x[static_cast<std::size_t>(k)] - d->a0[k - 3];
            f += v * v;
            if (!g.empty()) g[static_cast<std::size_t>(k)] = 2 * v;
          }
          return f;
        },
        &base);
    // Constraint values t − g_row ≤ 0, gradients by central differences.
    auto value = [&](const Data& d, const std::vector<double>& x) {
      std::vector<jl::solver::Task> levels;
      d.tasks->linearise(poses_at(d, x), levels);
      return d.target - (d.row == 0 ? levels[0].error[0] : levels[1].error[d.row - 1]);
    };
    struct Constraint {
      Data d;
      std::function<double(const Data&, const std::vector<double>&)> value;
    };
    std::vector<Constraint> cons;
    for (int row = 0; row < 3; ++row) {
      Data d = base;
      d.row = row;
      cons.push_back({d, value});
    }
    for (Constraint& c : cons) {
      opt.add_inequality_constraint(
          [](const std::vector<double>& x, std::vector<double>& g, void* data) {
            const auto* c = static_cast<const Constraint*>(data);
            if (!g.empty()) {
              for (std::size_t k = 0; k < 5; ++k) {
                std::vector<double> xp = x, xm = x;
                xp[k] += 1e-7;
                xm[k] -= 1e-7;
                g[k] = (c->value(c->d, xp) - c->value(c->d, xm)) / 2e-7;
              }
            }
            return c->value(c->d, x);
          },
          &c, 1e-9);
    }
    opt.set_xtol_abs(1e-9);
    opt.set_maxeval(3000);
    const Eigen::Vector3d d0 = jl::rotation::log(q0.conjugate() * sd.poses[0].rotation);
    std::vector<double> x{d0[0], d0[1], d0[2], sd.poses[1].angles[0], sd.poses[1].angles[1]};
    double f = 0.0;
    try {
      opt.optimize(x, f);
    } catch (const std::exception&) {
      continue;  // SLSQP stopped on round-off: no reference for this pose
    }
    if (!jl::solver::LimitTasks(arm_model(), kArm).valid(poses_at(base, x))) continue;  // SLSQP ended infeasible
    ++compared;
    const double ours = std::hypot(r.moved[0], r.moved[1]), theirs = std::sqrt(f);
    excess.push_back((ours - theirs) / kDeg);
    if (std::abs(ours - theirs) < 0.05 * kDeg) ++agreed;
  }
  ASSERT_GE(compared, 15);
  std::sort(excess.begin(), excess.end());
  const double median = excess[excess.size() / 2];
  double mean = 0.0;
  for (double e : excess) mean += e / static_cast<double>(excess.size());
  std::printf("[ projection vs SLSQP: %d poses, %d agree within 0.05°, excess median %.3f°, mean %.3f°, largest %.3f° ]\n", compared, agreed,
              median, mean, excess.back());
  // Measured (docs/solver.md): the boundary is bumpy at the primitives' scale, so from the same
  // seed both methods often reach the same local optimum, and SLSQP sometimes a better one.
  EXPECT_GE(agreed, compared / 2) << agreed << " of " << compared << " agree within 0.05°";
  EXPECT_LE(median, 0.05);
  EXPECT_LE(mean, 1.0);
}

TEST(Projection, BadInputIsReportedNotAborted) {
  const jl::solver::Projector proj(arm_model(), kArm);
  EXPECT_THROW((void)proj.project(std::vector<JointPose>{JointPose::of_angles(0, 0)}), jl::InvalidInputError);
  EXPECT_THROW((void)proj.project(std::vector<JointPose>{JointPose::of_angles(0, 0), JointPose::of_angles(0, 0)}), jl::InvalidInputError);
  std::vector<JointPose> nan{JointPose::of_rotation(Eigen::Quaterniond::Identity()), JointPose::of_angles(std::nan(""), 0)};
  EXPECT_THROW((void)proj.project(nan), jl::InvalidInputError);
  jl::solver::ProjectionParams bad;
  bad.seed_candidates = 0;
  EXPECT_THROW(jl::solver::Projector(arm_model(), kArm, bad), jl::InvalidInputError);
  jl::solver::ProjectionParams no_progress;
  no_progress.min_progress = -1e-4;
  EXPECT_THROW(jl::solver::Projector(arm_model(), kArm, no_progress), jl::InvalidInputError);
  no_progress.min_progress = std::nan("");
  EXPECT_THROW(jl::solver::Projector(arm_model(), kArm, no_progress), jl::InvalidInputError);
  jl::solver::ProjectionParams halvings;
  halvings.max_halvings = -1;
  EXPECT_THROW(jl::solver::Projector(arm_model(), kArm, halvings), jl::InvalidInputError);
  halvings.max_halvings = 61;  // (a huge count would never end a search that finds no descent)
  EXPECT_THROW(jl::solver::Projector(arm_model(), kArm, halvings), jl::InvalidInputError);
  halvings.max_halvings = 60;
  EXPECT_NO_THROW(jl::solver::Projector(arm_model(), kArm, halvings));
}

// The line search's budget trades iterations for distance: with fewer halvings the refinement
// stops sooner (fewer iterations in sum), and its results are valid under an independent check
// and no nearer in sum than with the default budget; with none, a step is taken only when the
// full one lowers the merit.
TEST(Projection, FewerLineSearchHalvingsStopSoonerAndStayValid) {
  jl::solver::ProjectionParams few, none;
  few.max_halvings = 2;
  none.max_halvings = 0;
  const jl::solver::Projector base(arm_model(), kArm), quick(arm_model(), kArm, few), quickest(arm_model(), kArm, none);
  const jl::solver::LimitTasks rule(arm_model(), kArm);
  std::mt19937_64 rng(31);
  int iterations_base = 0, iterations_quick = 0, iterations_quickest = 0;
  double moved_base = 0.0, moved_quick = 0.0;
  for (int i = 0; i < 200; ++i) {
    const auto p = random_arm(rng);
    const auto a = base.project(p);
    if (a.was_valid) continue;
    const auto b = quick.project(p);
    const auto c = quickest.project(p);
    ASSERT_TRUE(a.made_valid && b.made_valid && c.made_valid) << i;
    EXPECT_TRUE(rule.valid(b.poses)) << i;
    EXPECT_TRUE(rule.valid(c.poses)) << i;
    iterations_base += a.iterations;
    iterations_quick += b.iterations;
    iterations_quickest += c.iterations;
    moved_base += a.moved[0] + a.moved[1];
    moved_quick += b.moved[0] + b.moved[1];
  }
  EXPECT_LT(iterations_quick, iterations_base);
  EXPECT_LE(iterations_quickest, iterations_quick);
  EXPECT_LE(moved_base, moved_quick);
}

TEST(Projection, ALargerMinimumProgressStopsSoonerAndStaysValid) {
  std::mt19937_64 rng(23);
  jl::solver::ProjectionParams coarse;
  coarse.min_progress = 1e-2;
  const jl::solver::Projector fine_proj(arm_model(), kArm), coarse_proj(arm_model(), kArm, coarse);
  int fine_iterations = 0, coarse_iterations = 0, projected = 0;
  for (int i = 0; i < 200; ++i) {
    const auto p = random_arm(rng);
    const auto f = fine_proj.project(p);
    const auto c = coarse_proj.project(p);
    if (f.was_valid) continue;
    ++projected;
    EXPECT_TRUE(c.made_valid);
    EXPECT_LE(c.iterations, f.iterations) << "pose " << i;
    fine_iterations += f.iterations;
    coarse_iterations += c.iterations;
  }
  ASSERT_GT(projected, 100);
  EXPECT_LT(coarse_iterations, fine_iterations);
}

TEST(Projection, TablesKeepColumnsFramesAndUnknownJoints) {
  const jl::synthetic::SyntheticArm arm;
  jl::io::PoseTable t = arm.sweep(300, 5);
  // Make some frames impossible and one joint unknown in one frame.
  std::mt19937_64 rng(19);
  for (Eigen::Index f = 0; f < 300; f += 3) {
    const auto p = random_arm(rng);
    t.joints[0].values.col(f) = jl::rotation::to_wxyz(p[0].rotation);
    t.joints[1].values.col(f) = p[1].angles;
  }
  for (std::size_t f = 0; f < t.frames(); ++f) t.frame[f] = static_cast<std::int64_t>(1000 + 2 * f);
  t.joints[1].values.col(7).setConstant(std::nan(""));
  const auto out = jl::solver::project_table(arm_model(), t);
  ASSERT_EQ(out.table.frames(), t.frames());
  EXPECT_EQ(out.table.frame, t.frame);
  ASSERT_EQ(out.table.joints.size(), t.joints.size());
  EXPECT_FALSE(out.table.joints[1].known(7));
  EXPECT_TRUE(std::isnan(out.moved(1, 7)));
  const auto check = jl::limits::check_table(arm_model(), out.table);
  for (std::size_t f = 0; f < t.frames(); ++f) {
    EXPECT_TRUE(check.frame_valid(f)) << "frame " << f;
    if (out.frames[f].was_valid) {
      EXPECT_EQ(out.table.joints[0].values.col(static_cast<Eigen::Index>(f)), t.joints[0].values.col(static_cast<Eigen::Index>(f)));
    }
  }
}

// project_table projects the frames in an order of its own (near ones together, for the caches):
// a table of unordered poses, with a frame whose elbow is unknown, gives every frame the result
// Projector::project gives it alone, bit for bit, on one thread and on several.
TEST(Projection, TablesGiveEachFrameItsOwnResultWhateverTheOrder) {
  std::mt19937_64 rng(23);
  jl::io::PoseTable t;
  constexpr Eigen::Index kFrames = 300;
  jl::io::PoseColumn shoulder{"shoulder", 3, Eigen::MatrixXd(4, kFrames), 0};
  jl::io::PoseColumn elbow{"elbow", 2, Eigen::MatrixXd(2, kFrames), 0};
  for (Eigen::Index f = 0; f < kFrames; ++f) {
    const auto p = random_arm(rng);
    t.frame.push_back(f);
    shoulder.values.col(f) = jl::rotation::to_wxyz(p[0].rotation);
    elbow.values.col(f) = p[1].angles;
  }
  elbow.values.col(11).setConstant(std::nan(""));
  elbow.missing = 1;
  t.joints = {shoulder, elbow};
  const jl::solver::Projector both(arm_model(), kArm), alone(arm_model(), {"shoulder"});
  for (const unsigned threads : {1U, 2U}) {
    const auto out = jl::solver::project_table(arm_model(), t, {}, threads);
    int invalid = 0;
    for (Eigen::Index f = 0; f < kFrames; ++f) {
      std::vector<JointPose> in{JointPose::of_rotation(shoulder.quaternion(f))};
      if (elbow.known(f)) in.push_back(JointPose::of_angles(elbow.values(0, f), elbow.values(1, f)));
      const auto r = (elbow.known(f) ? both : alone).project(in);
      const auto& got = out.frames[static_cast<std::size_t>(f)];
      invalid += r.was_valid ? 0 : 1;
      ASSERT_EQ(got.was_valid, r.was_valid) << f;
      EXPECT_EQ(got.made_valid, r.made_valid) << f;
      EXPECT_EQ(got.iterations, r.iterations) << f;
      for (std::size_t j = 0; j < in.size(); ++j) EXPECT_EQ(out.moved(static_cast<Eigen::Index>(j), f), r.moved[j]) << f;
      Eigen::Quaterniond q = r.poses[0].rotation;
      if (q.dot(shoulder.quaternion(f)) < 0.0) q.coeffs() = -q.coeffs();
      EXPECT_EQ(out.table.joints[0].values.col(f), r.was_valid ? shoulder.values.col(f) : jl::rotation::to_wxyz(q)) << f;
      if (elbow.known(f)) {
        EXPECT_EQ(out.table.joints[1].values.col(f), r.poses[1].angles.head<2>()) << f;
      }
    }
    EXPECT_GT(invalid, 250);
  }
  // A pose that is not one (zero, or known but not finite: NaN in qw alone means unknown) is
  // reported naming its joint, as a frame's projection reports it, whatever the table's order.
  for (const bool zero : {true, false}) {
    jl::io::PoseTable b = t;
    if (zero) {
      b.joints[0].values.col(5).setZero();
    } else {
      b.joints[0].values(2, 5) = std::nan("");
    }
    try {
      (void)jl::solver::project_table(arm_model(), b);
      ADD_FAILURE() << "no error for " << (zero ? "a zero quaternion" : "a NaN component");
    } catch (const jl::InvalidInputError& e) {
      EXPECT_NE(std::string(e.what()).find("'shoulder'"), std::string::npos) << e.what();
    }
  }
}

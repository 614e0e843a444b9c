// Tests of the task-priority solver: the projector, priorities, exact and singular cases,
// inequalities (with clamping), the many-row data path, malformed input, the simple step, and
// solve() against NLopt's SLSQP on small nonlinear problems.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <nlopt.hpp>

#include "jointlimits/solver/task_priority.hpp"

namespace js = jointlimits::solver;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

MatrixXd random_matrix(std::mt19937_64& rng, Eigen::Index rows, Eigen::Index cols) {
  std::normal_distribution<double> normal(0.0, 1.0);
  MatrixXd m(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j) {
    for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = normal(rng);
  }
  return m;
}

VectorXd random_vector(std::mt19937_64& rng, Eigen::Index size) { return random_matrix(rng, size, 1); }

/// rows × k with orthonormal columns (k ≤ rows).
MatrixXd orthonormal(std::mt19937_64& rng, Eigen::Index rows, Eigen::Index k) {
  const Eigen::HouseholderQR<MatrixXd> qr(random_matrix(rng, rows, k));
  return qr.householderQ() * MatrixXd::Identity(rows, k);
}

/// m × n with the given singular values (size ≤ min(m, n)) and random singular vectors.
MatrixXd with_singular_values(std::mt19937_64& rng, Eigen::Index m, Eigen::Index n, const VectorXd& sigma) {
  const Eigen::Index k = sigma.size();
  return orthonormal(rng, m, k) * sigma.asDiagonal() * orthonormal(rng, n, k).transpose();
}

js::Task equality(MatrixXd j, VectorXd e, const char* name = "eq") {
  return {name, js::TaskKind::kEquality, std::move(j), std::move(e)};
}

js::Task inequality(MatrixXd j, VectorXd g, const char* name = "ineq") {
  return {name, js::TaskKind::kInequality, std::move(j), std::move(g)};
}

/// The rows of a task the step took: all rows of an equality; the rows of an inequality the step
/// leaves exactly at the target (an inactive row lands there only by coincidence).
MatrixXd taken_rows(const js::Task& t, const VectorXd& delta, const js::SolverParams& p) {
  if (t.kind == js::TaskKind::kEquality) return t.jacobian;
  MatrixXd out(0, t.jacobian.cols());
  for (Eigen::Index r = 0; r < t.error.size(); ++r) {
    if (std::abs(t.error(r) + t.jacobian.row(r).dot(delta) - p.inequality_target) > 1e-9) continue;
    out.conservativeResize(out.rows() + 1, Eigen::NoChange);
    out.row(out.rows() - 1) = t.jacobian.row(r);
  }
  return out;
}

bool all_finite(const js::StepResult& s) {
  if (!s.delta.allFinite() || !s.projector.allFinite()) return false;
  for (const js::LevelReport& l : s.levels) {
    if (!std::isfinite(l.damping) || !std::isfinite(l.sigma_min) || !std::isfinite(l.residual)) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// 1. Projector

TEST(TaskPriorityProjector, IsASymmetricIdempotentNullSpaceProjectorOnRandomProblems) {
  const js::SolverParams params;
  const int n = 7;
  int with_active_rows = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(seed);
    std::vector<js::Task> levels;
    levels.push_back(equality(random_matrix(rng, 2, n), 0.1 * random_vector(rng, 2), "two rows"));
    MatrixXd j1 = random_matrix(rng, 3, n);  // rank 2: the third row combines the first two
    j1.row(2) = 0.7 * j1.row(0) - 1.3 * j1.row(1);
    levels.push_back(equality(j1, 0.1 * random_vector(rng, 3), "rank deficient"));
    // An inequality level: rows 0 and 2 violated, row 1 far inside (active only when pushed).
    levels.push_back(inequality(random_matrix(rng, 3, n), (VectorXd(3) << -0.5, 10.0, -0.4).finished(), "limits"));
    levels.push_back(equality(random_matrix(rng, 3, n), 0.1 * random_vector(rng, 3), "fills the rest"));

    for (std::size_t k = 1; k <= levels.size(); ++k) {
      const js::StepResult s = js::priority_step(std::span(levels).first(k), n, params);
      ASSERT_EQ(s.delta.size(), n);
      ASSERT_EQ(s.levels.size(), k);
      const MatrixXd& P = s.projector;
      EXPECT_LT((P * P - P).norm(), 1e-9) << "seed " << seed << " level " << k - 1;
      EXPECT_LT((P - P.transpose()).norm(), 1e-9) << "seed " << seed << " level " << k - 1;
      // Ranks: 2, 2 (of 3 rows), the active inequality rows, then what is left of n.
      const int active = k > 2 ? s.levels[2].active_rows : 0;
      if (k == levels.size() && active == 2) ++with_active_rows;
      const std::vector<int> expected_rank{2, 2, active, std::min(3, n - 4 - active)};
      int total_rank = 0;
      for (std::size_t i = 0; i < k; ++i) {
        total_rank += s.levels[i].rank;
        const MatrixXd taken = taken_rows(levels[i], s.delta, params);
        EXPECT_EQ(s.levels[i].active_rows, taken.rows()) << "seed " << seed << " level " << i;
        EXPECT_EQ(s.levels[i].rank, expected_rank[i]) << "seed " << seed << " level " << i;
        EXPECT_LT((taken * P).norm(), 1e-9) << "seed " << seed << " level " << i;
      }
      EXPECT_NEAR(P.trace(), n - total_rank, 1e-9);
    }
  }
  EXPECT_GE(with_active_rows, 10);  // the inequality level is exercised, not always skipped
}

// Without diagnostics the priority step is the same bit for bit; only the projector (empty)
// and the σ_min of a Cholesky-solved lowest level (0) are left out. The simple rule needs its
// projector for the step and keeps it.
TEST(TaskPriorityProjector, DiagnosticsOffGivesTheSameStep) {
  js::SolverParams with, without;
  without.diagnostics = false;
  const int n = 6;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    std::mt19937_64 rng(seed);
    std::vector<js::Task> levels;
    levels.push_back(inequality(random_matrix(rng, 2, n), (VectorXd(2) << -0.3, 0.2).finished(), "limits"));
    levels.push_back(equality(random_matrix(rng, 2, n), 0.1 * random_vector(rng, 2), "two rows"));
    levels.push_back(equality(random_matrix(rng, 40, n), random_vector(rng, 40), "data"));
    const js::StepResult a = js::priority_step(levels, n, with);
    const js::StepResult b = js::priority_step(levels, n, without);
    ASSERT_EQ(a.delta.size(), n);
    EXPECT_EQ(a.delta, b.delta) << "seed " << seed;
    EXPECT_EQ(a.projector.rows(), n);
    EXPECT_EQ(b.projector.size(), 0);
    ASSERT_EQ(a.levels.size(), b.levels.size());
    for (std::size_t i = 0; i < a.levels.size(); ++i) {
      EXPECT_EQ(a.levels[i].active_rows, b.levels[i].active_rows);
      EXPECT_EQ(a.levels[i].rank, b.levels[i].rank);
      EXPECT_EQ(a.levels[i].residual, b.levels[i].residual);
      EXPECT_EQ(a.levels[i].damping, b.levels[i].damping);
      if (i + 1 < a.levels.size()) {
        EXPECT_EQ(a.levels[i].sigma_min, b.levels[i].sigma_min) << "seed " << seed << " level " << i;
      }
    }
    EXPECT_GT(a.levels.back().sigma_min, 0.0) << "seed " << seed;  // the data level: solved by Cholesky
    EXPECT_EQ(b.levels.back().sigma_min, 0.0) << "seed " << seed;
    // The simple rule: the same step and its n × n projector either way.
    const js::StepResult sa = js::step(levels, n, with, js::StepRule::kSimple);
    const js::StepResult sb = js::step(levels, n, without, js::StepRule::kSimple);
    ASSERT_EQ(sa.delta.size(), n);
    EXPECT_EQ(sa.delta, sb.delta) << "seed " << seed;
    EXPECT_EQ(sb.projector.rows(), n);
    EXPECT_EQ(sa.projector, sb.projector);
  }
}

// ---------------------------------------------------------------------------------------------
// 2. Priority

TEST(TaskPriorityPriority, LowerLevelsNeverDegradeASatisfiedHigherLevel) {
  const js::SolverParams params;
  const int n = 7;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(100 + seed);
    // Full row rank, well conditioned (σ ∈ {2, 1} ≥ ε): no damping on level 0.
    const MatrixXd j0 = with_singular_values(rng, 2, n, (VectorXd(2) << 2.0, 1.0).finished());
    const VectorXd e0 = random_vector(rng, 2);
    const std::vector<js::Task> alone{equality(j0, e0)};
    // Lower levels that want something else along level 0's rows too.
    const std::vector<js::Task> three{equality(j0, e0), equality(random_matrix(rng, 4, n), 5.0 * random_vector(rng, 4)),
                                      equality(random_matrix(rng, n, n), 5.0 * random_vector(rng, n))};
    const js::StepResult a = js::priority_step(alone, n, params);
    const js::StepResult b = js::priority_step(three, n, params);
    ASSERT_EQ(b.delta.size(), n);
    EXPECT_EQ(a.levels[0].damping, 0.0);
    EXPECT_LT((j0 * a.delta - e0).norm(), 1e-9);
    EXPECT_LT((j0 * b.delta - e0).norm(), 1e-9);
    EXPECT_LT(a.levels[0].residual, 1e-9);
    EXPECT_NEAR(b.levels[0].residual, a.levels[0].residual, 1e-9);
    // The lower levels did move (they are not ignored), only in level 0's null space.
    EXPECT_GT((b.delta - a.delta).norm(), 1e-3);
    EXPECT_LT((j0 * (b.delta - a.delta)).norm(), 1e-9);
  }
}

// ---------------------------------------------------------------------------------------------
// 3. Exact cases

TEST(TaskPriorityExact, SquareFullRankLevelInvertsTheJacobian) {
  std::mt19937_64 rng(7);
  const MatrixXd j = with_singular_values(rng, 5, 5, (VectorXd(5) << 3.0, 2.0, 1.5, 1.0, 0.5).finished());
  const VectorXd e = random_vector(rng, 5);
  const js::StepResult s = js::priority_step(std::vector{equality(j, e)}, 5);
  ASSERT_EQ(s.delta.size(), 5);
  EXPECT_LT((s.delta - j.lu().solve(e)).norm(), 1e-12);
  EXPECT_EQ(s.levels[0].rank, 5);
  EXPECT_NEAR(s.levels[0].sigma_min, 0.5, 1e-12);
  EXPECT_LT(s.projector.norm(), 1e-12);
}

TEST(TaskPriorityExact, OrthogonalRowSpacesAreBothMetExactly) {
  std::mt19937_64 rng(8);
  const MatrixXd q = orthonormal(rng, 6, 5).transpose();  // five orthonormal rows
  const MatrixXd j0 = 2.0 * q.topRows(2), j1 = 0.5 * q.bottomRows(3);
  const VectorXd e0 = random_vector(rng, 2), e1 = random_vector(rng, 3);
  const js::StepResult s = js::priority_step(std::vector{equality(j0, e0), equality(j1, e1)}, 6);
  ASSERT_EQ(s.delta.size(), 6);
  EXPECT_LT((j0 * s.delta - e0).norm(), 1e-12);
  EXPECT_LT((j1 * s.delta - e1).norm(), 1e-12);
  EXPECT_LT(s.levels[0].residual, 1e-12);
  EXPECT_LT(s.levels[1].residual, 1e-12);
  EXPECT_EQ(s.levels[1].rank, 3);
  // Minimum norm: nothing outside the two row spaces.
  EXPECT_LT((s.delta - (j0.transpose() * e0 / 4.0 + j1.transpose() * e1 * 4.0)).norm(), 1e-12);
}

TEST(TaskPriorityExact, FullyConflictingLowerLevelIsOverruled) {
  // Same row, different targets: level 0 wins, level 1 reports what it could not reach.
  const MatrixXd j = (MatrixXd(1, 3) << 1.0, 0.0, 0.0).finished();
  const js::StepResult s =
      js::priority_step(std::vector{equality(j, VectorXd::Constant(1, 1.0)), equality(j, VectorXd::Constant(1, 3.0))}, 3);
  ASSERT_EQ(s.delta.size(), 3);
  EXPECT_LT((s.delta - Eigen::Vector3d(1.0, 0.0, 0.0)).norm(), 1e-15);
  EXPECT_EQ(s.levels[0].residual, 0.0);
  EXPECT_EQ(s.levels[1].rank, 0);
  EXPECT_NEAR(s.levels[1].residual, 2.0, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// 4. Singular tasks and damping

TEST(TaskPrioritySingular, DuplicateRowsGiveAFiniteStepAndTheirRank) {
  std::mt19937_64 rng(9);
  MatrixXd j = random_matrix(rng, 3, 5);
  j.row(2) = j.row(0);
  VectorXd e = random_vector(rng, 3);
  e(2) = e(0);  // consistent: met exactly
  js::StepResult s = js::priority_step(std::vector{equality(j, e)}, 5);
  ASSERT_EQ(s.delta.size(), 5);
  EXPECT_TRUE(all_finite(s));
  EXPECT_EQ(s.levels[0].rank, 2);
  EXPECT_LT(s.levels[0].residual, 1e-9);
  e(2) = e(0) + 1.0;  // inconsistent: the least-squares compromise, residual 1/√2
  s = js::priority_step(std::vector{equality(j, e)}, 5);
  EXPECT_TRUE(all_finite(s));
  EXPECT_EQ(s.levels[0].rank, 2);
  EXPECT_NEAR(s.levels[0].residual, std::sqrt(0.5), 1e-9);
}

TEST(TaskPrioritySingular, ZeroJacobianContributesNothing) {
  const VectorXd e = Eigen::Vector3d(1.0, -2.0, 0.5);
  const js::StepResult s = js::priority_step(std::vector{equality(MatrixXd::Zero(3, 4), e)}, 4);
  ASSERT_EQ(s.delta.size(), 4);
  EXPECT_TRUE(all_finite(s));
  EXPECT_EQ(s.delta, VectorXd::Zero(4));
  EXPECT_EQ(s.levels[0].rank, 0);
  EXPECT_EQ(s.levels[0].sigma_min, 0.0);
  EXPECT_EQ(s.levels[0].damping, 0.0);
  EXPECT_NEAR(s.levels[0].residual, e.norm(), 1e-15);
  EXPECT_EQ(s.projector, MatrixXd::Identity(4, 4));
}

TEST(TaskPrioritySingular, SingularValuesBelowTheRankToleranceAreDropped) {
  std::mt19937_64 rng(10);
  const MatrixXd j = with_singular_values(rng, 3, 6, (VectorXd(3) << 1.0, 0.5, 1e-12).finished());
  const js::StepResult s = js::priority_step(std::vector{equality(j, random_vector(rng, 3))}, 6);
  EXPECT_TRUE(all_finite(s));
  EXPECT_EQ(s.levels[0].rank, 2);
  EXPECT_NEAR(s.levels[0].sigma_min, 0.5, 1e-12);
  EXPECT_LT(s.delta.norm(), 100.0);
}

TEST(TaskPrioritySingular, NearSingularLevelIsDampedByTheRule) {
  std::mt19937_64 rng(11);
  js::SolverParams params;  // ε = 1e-2, λ_max = 0.1
  const double sigma_min = 0.004;
  const MatrixXd j = with_singular_values(rng, 3, 6, (VectorXd(3) << 1.0, 0.5, sigma_min).finished());
  const VectorXd e = random_vector(rng, 3);
  const js::StepResult s = js::priority_step(std::vector{equality(j, e)}, 6, params);
  ASSERT_EQ(s.delta.size(), 6);
  const double q = sigma_min / params.singular_region;
  const double lambda2 = (1.0 - q * q) * params.max_damping * params.max_damping;
  EXPECT_EQ(s.levels[0].rank, 3);
  EXPECT_NEAR(s.levels[0].sigma_min, sigma_min, 1e-12);
  EXPECT_NEAR(s.levels[0].damping, std::sqrt(lambda2), 1e-12);
  const VectorXd damped = j.transpose() * (j * j.transpose() + lambda2 * MatrixXd::Identity(3, 3)).ldlt().solve(e);
  EXPECT_LT((s.delta - damped).norm(), 1e-10);
  // The undamped step would be ~1/σ_min times larger along the weak direction.
  EXPECT_LT(s.delta.norm(), 20.0);
  // A floor above the rule's λ wins.
  params.min_damping = 0.2;
  EXPECT_NEAR(js::priority_step(std::vector{equality(j, e)}, 6, params).levels[0].damping, 0.2, 1e-15);
}

TEST(TaskPrioritySingular, WellConditionedLevelGetsOnlyTheFloor) {
  std::mt19937_64 rng(12);
  const MatrixXd j = with_singular_values(rng, 3, 6, (VectorXd(3) << 1.0, 0.5, 0.02).finished());
  const VectorXd e = random_vector(rng, 3);
  for (const double floor : {0.0, 0.05, -0.1}) {
    js::SolverParams params;
    params.min_damping = floor;
    const js::StepResult s = js::priority_step(std::vector{equality(j, e)}, 6, params);
    EXPECT_EQ(s.levels[0].damping, std::max(0.0, floor)) << floor;
  }
}

// ---------------------------------------------------------------------------------------------
// 5. Inequalities

// A constraint value comfortably above the default target (2 × 5e-4).
constexpr double kAbove = 1e-3;

TEST(TaskPriorityInequality, InactiveRowsProduceNoMotion) {
  const js::SolverParams params;
  std::mt19937_64 rng(13);
  const MatrixXd j = random_matrix(rng, 3, 4);
  // At or above the margin, and between target and margin with nothing pushing: no motion.
  for (const VectorXd& g : {VectorXd(Eigen::Vector3d(kAbove, 0.5, 3.0)),
                            VectorXd(Eigen::Vector3d(params.inequality_target, 0.9 * kAbove, 1.0))}) {
    const js::StepResult s = js::priority_step(std::vector{inequality(j, g)}, 4, params);
    ASSERT_EQ(s.delta.size(), 4);
    EXPECT_EQ(s.delta, VectorXd::Zero(4));
    EXPECT_EQ(s.levels[0].active_rows, 0);
    EXPECT_EQ(s.projector, MatrixXd::Identity(4, 4));
  }
}

TEST(TaskPriorityInequality, ActiveRowAimsAtTheTarget) {
  const js::SolverParams params;
  const MatrixXd j = (MatrixXd(1, 3) << 0.5, -1.0, 2.0).finished();
  const js::StepResult s = js::priority_step(std::vector{inequality(j, VectorXd::Constant(1, -0.2))}, 3, params);
  ASSERT_EQ(s.delta.size(), 3);
  EXPECT_EQ(s.levels[0].active_rows, 1);
  EXPECT_NEAR((j * s.delta)(0), params.inequality_target + 0.2, 1e-15);
}

TEST(TaskPriorityInequality, MixedActiveAndInactiveRows) {
  const js::SolverParams params;
  std::mt19937_64 rng(14);
  const MatrixXd j = random_matrix(rng, 4, 5);
  const VectorXd g = (VectorXd(4) << -0.1, 0.5, -0.3, 2.0).finished();
  // A data level that pushes every row down: the inactive rows may go down, the active ones not.
  const std::vector<js::Task> levels{inequality(j, g), equality(j, VectorXd::Constant(4, -0.05))};
  const js::StepResult s = js::priority_step(levels, 5, params);
  ASSERT_EQ(s.delta.size(), 5);
  EXPECT_EQ(s.levels[0].active_rows, 2);
  EXPECT_EQ(s.levels[0].rank, 2);
  const VectorXd moved = j * s.delta;
  EXPECT_NEAR(moved(0), params.inequality_target + 0.1, 1e-12);
  EXPECT_NEAR(moved(2), params.inequality_target + 0.3, 1e-12);
  EXPECT_NEAR(moved(1), -0.05, 1e-12);  // the data level met on the inactive rows
  EXPECT_NEAR(moved(3), -0.05, 1e-12);
}

TEST(TaskPriorityInequality, RowHoldsOnlyWhileLowerLevelsPushIntoIt) {
  const js::SolverParams params;
  const double g0 = params.inequality_target;  // a pose a previous step left at the target
  const MatrixXd j = (MatrixXd(1, 2) << 1.0, 0.0).finished();
  const MatrixXd data_j = MatrixXd::Identity(2, 2);
  // Data pushes into the constraint (x₁ down): clamped at the target, x₂ still free.
  js::StepResult s = js::priority_step(
      std::vector{inequality(j, VectorXd::Constant(1, g0)), equality(data_j, Eigen::Vector2d(-0.3, 0.2))}, 2, params);
  ASSERT_EQ(s.delta.size(), 2);
  EXPECT_EQ(s.levels[0].active_rows, 1);
  EXPECT_NEAR(s.delta(0), 0.0, 1e-15);
  EXPECT_NEAR(s.delta(1), 0.2, 1e-15);
  // A row between target and margin may come down to the target, not below.
  s = js::priority_step(std::vector{inequality(j, VectorXd::Constant(1, 0.9 * kAbove)),
                                    equality(data_j, Eigen::Vector2d(-0.3, 0.2))},
                        2, params);
  EXPECT_NEAR(0.9 * kAbove + s.delta(0), params.inequality_target, 1e-15);
  // Data pulls the pose inside: the constraint lets go, the data step is taken unchanged, also
  // from a violated row the data pulls out by more than the constraint asks.
  for (const double g : {g0, 0.5 * g0, -0.1}) {
    s = js::priority_step(
        std::vector{inequality(j, VectorXd::Constant(1, g)), equality(data_j, Eigen::Vector2d(0.3, 0.2))}, 2, params);
    EXPECT_EQ(s.levels[0].active_rows, 0) << g;
    EXPECT_LT((s.delta - Eigen::Vector2d(0.3, 0.2)).norm(), 1e-15) << g;
  }
  // A row far inside that the data would push across the boundary in one step is stopped at the
  // target (wherever it starts: no activation margin lets a large step through).
  s = js::priority_step(
      std::vector{inequality(j, VectorXd::Constant(1, 0.2)), equality(data_j, Eigen::Vector2d(-0.5, 0.2))}, 2, params);
  EXPECT_EQ(s.levels[0].active_rows, 1);
  EXPECT_NEAR(0.2 + s.delta(0), params.inequality_target, 1e-15);
  EXPECT_NEAR(s.delta(1), 0.2, 1e-15);
}

TEST(TaskPriorityInequality, OnlyTheRowsNeededAreHeld) {
  // The data step (−1, 1) alone takes both rows below the target. Holding the worse one (x₁)
  // keeps the other inside already; holding both would block the data's x₂ motion too.
  const js::SolverParams params;
  const MatrixXd j = (MatrixXd(2, 2) << 1.0, 0.0, 1.0, 0.2).finished();
  const js::StepResult s = js::priority_step(
      std::vector{inequality(j, Eigen::Vector2d(0.5, 0.5)), equality(MatrixXd::Identity(2, 2), Eigen::Vector2d(-1.0, 1.0))},
      2, params);
  ASSERT_EQ(s.delta.size(), 2);
  EXPECT_EQ(s.levels[0].active_rows, 1);
  EXPECT_LT((s.delta - Eigen::Vector2d(params.inequality_target - 0.5, 1.0)).norm(), 1e-15);
  EXPECT_GT(0.5 + j.row(1).dot(s.delta), params.inequality_target);
}

// ---------------------------------------------------------------------------------------------
// 6. A data level of many rows

TEST(TaskPriorityDataTerm, ManyRowsMatchTheNormalEquationsInTheNullSpace) {
  std::mt19937_64 rng(15);
  const int n = 6, m = 2000;
  const MatrixXd j0 = random_matrix(rng, 2, n);
  const VectorXd e0 = random_vector(rng, 2);
  const MatrixXd jd = random_matrix(rng, m, n);
  const VectorXd ed = random_vector(rng, m);
  const std::vector<js::Task> levels{equality(j0, e0), equality(jd, ed, "data")};

  // Explicitly: Δθ₀ = J₀⁺ e₀, then z minimising |e_d − J_d (Δθ₀ + N z)|², N a null-space basis.
  const Eigen::JacobiSVD<MatrixXd> svd0(j0, Eigen::ComputeFullV);
  const MatrixXd N = svd0.matrixV().rightCols(n - 2);
  const VectorXd d0 = j0.transpose() * (j0 * j0.transpose()).ldlt().solve(e0);
  const VectorXd r = ed - jd * d0;
  const MatrixXd jn = jd * N;
  const VectorXd expected = d0 + N * (jn.transpose() * jn).ldlt().solve(jn.transpose() * r);

  js::StepResult s = js::priority_step(levels, n);
  ASSERT_EQ(s.delta.size(), n);
  EXPECT_LT((s.delta - expected).norm(), 1e-9 * (1.0 + expected.norm()));
  EXPECT_EQ(s.levels[1].active_rows, m);
  // The projected-out directions are exactly zero singular values, not √ε-sized ones: rank 4, no
  // damping.
  EXPECT_EQ(s.levels[1].rank, n - 2);
  EXPECT_EQ(s.levels[1].damping, 0.0);
  EXPECT_NEAR(s.levels[1].residual, (ed - jd * expected).norm(), 1e-9);
  EXPECT_LT((j0 * s.delta - e0).norm(), 1e-9);

  // Levenberg-Marquardt floor (on both levels): Δθ = Δθ₀ + (AᵀA + λ²I)⁻¹ Aᵀ (e_d − J_d Δθ₀),
  // A = J_d P₀, Δθ₀ = J₀ᵀ (J₀J₀ᵀ + λ²I)⁻¹ e₀.
  js::SolverParams params;
  params.min_damping = 3.0;
  s = js::priority_step(levels, n, params);
  const MatrixXd P0 = N * N.transpose();
  const MatrixXd a = jd * P0;
  const VectorXd d0_damped = j0.transpose() * (j0 * j0.transpose() + 9.0 * MatrixXd::Identity(2, 2)).ldlt().solve(e0);
  const VectorXd damped = d0_damped + (a.transpose() * a + 9.0 * MatrixXd::Identity(n, n))
                                          .ldlt()
                                          .solve(a.transpose() * (ed - jd * d0_damped));
  EXPECT_EQ(s.levels[1].damping, 3.0);
  EXPECT_LT((s.delta - damped).norm(), 1e-9 * (1.0 + damped.norm()));
  EXPECT_GT((damped - expected).norm(), 1e-4);  // the floor does change the step
}

/// The recursion of the header, computed the plain way: the Jacobi SVD of J_i P_{i−1} with P an
/// n × n matrix (equality levels only).
js::StepResult reference_step(const std::vector<js::Task>& levels, int n, const js::SolverParams& p) {
  js::StepResult out;
  out.delta = VectorXd::Zero(n);
  out.projector = MatrixXd::Identity(n, n);
  for (const js::Task& t : levels) {
    const MatrixXd a = t.jacobian * out.projector;
    const Eigen::JacobiSVD<MatrixXd> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const VectorXd& s = svd.singularValues();
    Eigen::Index kept = 0;
    while (kept < s.size() && s(kept) > 0.0 && s(kept) >= p.rank_tolerance * s(0) && s(kept) >= p.rank_tolerance) ++kept;
    js::LevelReport rep;
    rep.rank = static_cast<int>(kept);
    if (kept > 0) {
      rep.sigma_min = s(kept - 1);
      double l2 = 0.0;
      if (rep.sigma_min < p.singular_region) {
        const double q = rep.sigma_min / p.singular_region;
        l2 = (1.0 - q * q) * p.max_damping * p.max_damping;
      }
      l2 = std::max(l2, p.min_damping * p.min_damping);
      rep.damping = std::sqrt(l2);
      const MatrixXd u = svd.matrixU().leftCols(kept), v = svd.matrixV().leftCols(kept);
      VectorXd c = u.transpose() * (t.error - t.jacobian * out.delta);
      for (Eigen::Index i = 0; i < kept; ++i) c(i) *= s(i) / (s(i) * s(i) + l2);
      out.delta += v * c;
      out.projector -= v * v.transpose();
    }
    out.levels.push_back(rep);
  }
  return out;
}

// priority_step against the plain formula at one damping floor: step, projector, and per level
// rank, σ_min and damping, within `tol` (relative for the step and σ_min). Returns the step.
js::StepResult expect_matches_reference(const std::vector<js::Task>& levels, int n, double floor, double tol,
                                        const std::string& label) {
  js::SolverParams params;
  params.min_damping = floor;
  const js::StepResult s = js::priority_step(levels, n, params);
  const js::StepResult ref = reference_step(levels, n, params);
  EXPECT_EQ(s.delta.size(), n) << label;
  if (s.delta.size() != n) return s;
  EXPECT_LT((s.delta - ref.delta).norm(), tol * (1.0 + ref.delta.norm())) << label;
  EXPECT_LT((s.projector - ref.projector).norm(), tol) << label;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    EXPECT_EQ(s.levels[i].rank, ref.levels[i].rank) << label << " level " << i;
    EXPECT_NEAR(s.levels[i].sigma_min, ref.levels[i].sigma_min, tol * (1.0 + ref.levels[i].sigma_min)) << label << " level " << i;
    EXPECT_NEAR(s.levels[i].damping, ref.levels[i].damping, tol) << label << " level " << i;
  }
  return s;
}

// Each level is decomposed one of three ways (one row; an eigensolver on the Gram matrix when it
// is well conditioned; else the SVD): all must agree with the plain SVD formula, on either side
// of the switch (σ_min/σ_max = 10⁻⁴), for wide, square and tall levels; with n = 7 on the
// solver's fixed-capacity matrices (n ≤ 8), with n = 11 on its heap-allocated ones.
TEST(TaskPriorityDecomposition, MatchesThePlainSvdFormulaOnEitherSideOfTheSwitch) {
  int cases = 0;
  for (const int n : {7, 11}) {
    for (const double weakest : {0.5, 3e-3, 2e-4, 5e-5, 1e-6}) {
      for (std::uint64_t seed = 1; seed <= 6; ++seed) {
        std::mt19937_64 rng(100 * seed + static_cast<std::uint64_t>(-std::log10(weakest) * 10));
        std::vector<js::Task> levels;
        levels.push_back(equality(random_matrix(rng, 1, n), random_vector(rng, 1), "one row"));
        levels.push_back(equality(with_singular_values(rng, 2, n, (VectorXd(2) << 1.0, weakest).finished()),
                                  random_vector(rng, 2), "wide"));
        levels.push_back(equality(with_singular_values(rng, n - 1, n, (VectorXd(3) << 2.0, 1.0, weakest).finished()),
                                  random_vector(rng, n - 1), "rank 3 of n − 1 rows"));
        levels.push_back(equality(random_matrix(rng, n + 2, n), random_vector(rng, n + 2), "the rest"));
        for (const double floor : {0.0, 0.05}) {
          (void)expect_matches_reference(levels, n, floor, 1e-7,
                                         "n " + std::to_string(n) + " weakest " + std::to_string(weakest) + " seed " + std::to_string(seed));
          ++cases;
        }
      }
    }
  }
  EXPECT_EQ(cases, 120);
}

// A level with more rows than unknowns is compressed once per step, through its Gram matrix when
// that is well conditioned, else by a Householder QR: both must give the plain formula's step,
// ranks and residual.
TEST(TaskPriorityDecomposition, TallLevelsCompressEitherWay) {
  const int n = 7;
  for (const double weakest : {0.5, 3e-3, 5e-5, 0.0}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      std::mt19937_64 rng(seed + 50);
      VectorXd sigma(n);
      sigma << 3.0, 2.0, 1.5, 1.0, 0.7, 0.4, weakest;
      const MatrixXd data = with_singular_values(rng, 40, n, weakest > 0.0 ? sigma : VectorXd(sigma.head(n - 1)));
      const VectorXd e = random_vector(rng, 40);
      // Alone (its weak direction seen) and below a row taking its weak direction away.
      const Eigen::JacobiSVD<MatrixXd> svd(data, Eigen::ComputeFullV);
      const MatrixXd weak_row = svd.matrixV().col(n - 1).transpose() + 0.1 * random_matrix(rng, 1, n);
      for (const bool below_a_row : {false, true}) {
        std::vector<js::Task> levels{equality(data, e, "data")};
        if (below_a_row) levels.insert(levels.begin(), equality(weak_row, random_vector(rng, 1), "row"));
        const std::string label = "weakest " + std::to_string(weakest) + " seed " + std::to_string(seed);
        const js::StepResult s = expect_matches_reference(levels, n, 0.01, 1e-8, label);
        ASSERT_EQ(s.delta.size(), n);
        const std::size_t d = levels.size() - 1;
        EXPECT_EQ(s.levels[d].active_rows, 40);
        EXPECT_NEAR(s.levels[d].residual, (e - data * s.delta).norm(), 1e-9 * e.norm()) << label;
      }
    }
  }
}

// Exactly zero rows (a limit outside its field's support) and columns (degrees of freedom no data
// point explains) are set aside before the decomposition; the unit vectors of untouched
// coordinates stay in the null-space basis, so a zero column of a lower level stays exactly zero
// there. The step, projector, ranks and damping must still be those of the plain formula.
TEST(TaskPriorityDecomposition, ZeroRowsAndColumnsAreSetAsideExactly) {
  const int n = 8;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    std::mt19937_64 rng(seed);
    MatrixXd limit = random_matrix(rng, 3, n);
    limit.row(1).setZero();                     // outside the support
    limit.block(0, 4, 3, 4).setZero();          // touches coordinates 0-3 only
    MatrixXd data = random_matrix(rng, 12, n);
    data.col(2).setZero();                      // unobserved, inside the limit's coordinates
    data.col(6).setZero();                      // unobserved, untouched by the limit
    if (seed % 2 == 0) data.col(7).setZero();
    const std::vector<js::Task> levels{equality(limit, random_vector(rng, 3), "limit"),
                                       equality(data, random_vector(rng, 12), "data")};
    for (const double floor : {0.0, 0.05}) {
      const js::StepResult s = expect_matches_reference(levels, n, floor, 1e-9, "seed " + std::to_string(seed));
      ASSERT_EQ(s.delta.size(), n);
      EXPECT_EQ(s.levels[0].rank, 2) << "seed " << seed;
      // The unobserved coordinate the limit does not touch does not move.
      EXPECT_EQ(s.delta(6), 0.0) << "seed " << seed;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// 7. Malformed input

TEST(TaskPriorityMalformed, GivesAnEmptyStep) {
  const MatrixXd j = MatrixXd::Identity(2, 3);
  const VectorXd e = Eigen::Vector2d(1.0, 2.0);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  MatrixXd j_nan = j;
  j_nan(1, 2) = nan;
  VectorXd e_inf = e;
  e_inf(0) = inf;
  js::SolverParams nan_params;
  nan_params.max_damping = nan;
  auto empty = [](const js::StepResult& s) { return s.delta.size() == 0 && s.levels.empty(); };
  const js::Task good = equality(j, e);
  EXPECT_FALSE(empty(js::priority_step(std::vector{good}, 3)));
  EXPECT_TRUE(empty(js::priority_step(std::vector{good}, 4)));                                // columns ≠ n
  EXPECT_TRUE(empty(js::priority_step(std::vector{good, equality(j, VectorXd::Ones(3))}, 3)));  // rows ≠ error
  EXPECT_TRUE(empty(js::priority_step(std::vector{good, equality(j_nan, e)}, 3)));
  EXPECT_TRUE(empty(js::priority_step(std::vector{good, inequality(j, e_inf)}, 3)));
  EXPECT_TRUE(empty(js::priority_step(std::vector{good}, -1)));
  EXPECT_TRUE(empty(js::priority_step(std::vector{good}, 3, nan_params)));
  EXPECT_TRUE(empty(js::simple_step(good, equality(j_nan, e), 3)));
  EXPECT_TRUE(empty(js::simple_step(equality(j, e_inf), good, 3)));
  EXPECT_TRUE(empty(js::simple_step(good, good, 2)));
  // Finite entries whose (undamped) step overflows are reported the same way, never as inf.
  js::SolverParams undamped;
  undamped.singular_region = 0.0;
  EXPECT_TRUE(empty(js::priority_step(std::vector{equality(j * 1e-5, e * 1e307)}, 3, undamped)));
  EXPECT_FALSE(empty(js::priority_step(std::vector{equality(j * 1e-5, e * 1e290)}, 3, undamped)));
  // No levels: a zero step.
  const js::StepResult none = js::priority_step(std::span<const js::Task>(), 3);
  EXPECT_EQ(none.delta, VectorXd::Zero(3));
  EXPECT_EQ(none.projector, MatrixXd::Identity(3, 3));
}

TEST(SolveInvalid, MalformedOrNonFiniteLinearisationIsReported) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  int applied = 0;
  auto problem_with = [&](std::function<void(std::vector<js::Task>&)> lin) {
    return js::Problem{2, std::move(lin), [&](const VectorXd&) { ++applied; }};
  };
  const js::Problem bad_columns = problem_with([](std::vector<js::Task>& l) {
    l = {equality(MatrixXd::Identity(2, 3), VectorXd::Ones(2))};
  });
  const js::Problem non_finite = problem_with([&](std::vector<js::Task>& l) {
    l = {equality(MatrixXd::Identity(2, 2), Eigen::Vector2d(1.0, nan))};
  });
  // The number of levels changes after the first step.
  int calls = 0;
  const js::Problem changing = problem_with([&](std::vector<js::Task>& l) {
    l.assign(calls++ == 0 ? 1 : 2, equality(MatrixXd::Identity(2, 2), VectorXd::Ones(2)));
  });
  for (const js::StepRule rule : {js::StepRule::kPriority, js::StepRule::kSimple}) {
    applied = 0;
    calls = 0;
    EXPECT_EQ(js::solve(bad_columns, {}, rule).outcome, js::Outcome::kInvalidInput);
    EXPECT_EQ(js::solve(non_finite, {}, rule).outcome, js::Outcome::kInvalidInput);
    EXPECT_EQ(applied, 0);
    const js::SolveResult r = js::solve(changing, {}, rule);
    EXPECT_EQ(r.outcome, js::Outcome::kInvalidInput);
    EXPECT_EQ(r.iterations, 1);
  }
  EXPECT_EQ(js::solve(js::Problem{2, nullptr, [](const VectorXd&) {}}).outcome, js::Outcome::kInvalidInput);
  js::Problem negative = bad_columns;
  negative.dof = -1;
  EXPECT_EQ(js::solve(negative).outcome, js::Outcome::kInvalidInput);
}

// ---------------------------------------------------------------------------------------------
// 8. The simple step against the priority step

TEST(SimpleStep, MeetsTheConstraintButLeavesMoreDataResidualThanThePriorityStep) {
  const js::SolverParams params;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(200 + seed);
    const int n = 5;
    const MatrixXd jc = with_singular_values(rng, 2, n, (VectorXd(2) << 1.5, 0.8).finished());
    const VectorXd c = random_vector(rng, 2);
    const MatrixXd jd = with_singular_values(rng, n, n, (VectorXd(n) << 3.0, 2.0, 1.0, 0.5, 0.3).finished());
    const VectorXd ed = random_vector(rng, n);
    const js::Task constraint = equality(jc, c), data = equality(jd, ed);
    const js::StepResult simple = js::simple_step(constraint, data, n, params);
    const js::StepResult priority = js::priority_step(std::vector{constraint, data}, n, params);
    ASSERT_EQ(simple.delta.size(), n);
    ASSERT_EQ(simple.levels.size(), 2u);
    EXPECT_LT((jc * simple.delta - c).norm(), 1e-9);
    EXPECT_LT((jc * priority.delta - c).norm(), 1e-9);
    const double rs = (ed - jd * simple.delta).norm(), rp = (ed - jd * priority.delta).norm();
    EXPECT_LE(rp, rs + 1e-12) << "seed " << seed;
    EXPECT_NEAR(simple.levels[1].residual, rs, 1e-12);
    EXPECT_NEAR(priority.levels[1].residual, rp, 1e-12);
  }
  // Constructed: constraint x₁ = 0, data x₁ + x₂ = 1. The simple step projects the data's own
  // step (½, ½) to (0, ½), residual ½; the priority step solves the data in the null space: (0, 1).
  const js::Task constraint = equality((MatrixXd(1, 2) << 1.0, 0.0).finished(), VectorXd::Zero(1));
  const js::Task data = equality((MatrixXd(1, 2) << 1.0, 1.0).finished(), VectorXd::Ones(1));
  const js::StepResult simple = js::simple_step(constraint, data, 2, params);
  const js::StepResult priority = js::priority_step(std::vector{constraint, data}, 2, params);
  EXPECT_LT((simple.delta - Eigen::Vector2d(0.0, 0.5)).norm(), 1e-15);
  EXPECT_LT((priority.delta - Eigen::Vector2d(0.0, 1.0)).norm(), 1e-15);
  EXPECT_NEAR(simple.levels[1].residual, 0.5, 1e-15);
  EXPECT_NEAR(priority.levels[1].residual, 0.0, 1e-15);
}

TEST(SimpleStep, InequalityConstraintUsesItsActiveRows) {
  const js::SolverParams params;
  const MatrixXd jc = (MatrixXd(2, 3) << 1.0, 0.0, 0.0, 0.0, 1.0, 0.0).finished();
  const js::Task constraint = inequality(jc, Eigen::Vector2d(-0.2, 1.0));  // row 0 active only
  const js::Task data = equality(MatrixXd::Identity(3, 3), Eigen::Vector3d(-1.0, -0.1, 0.4));
  const js::StepResult s = js::simple_step(constraint, data, 3, params);
  ASSERT_EQ(s.delta.size(), 3);
  EXPECT_EQ(s.levels[0].active_rows, 1);
  EXPECT_LT((s.delta - Eigen::Vector3d(0.2 + params.inequality_target, -0.1, 0.4)).norm(), 1e-15);
}

// ---------------------------------------------------------------------------------------------
// 9. solve() against NLopt's SLSQP

/// g(x) = ±(|x − c|² − r²) ≥ 0: outside (+) or inside (−) a ball.
struct Ball {
  VectorXd centre;
  double radius = 1.0;
  bool outside = true;
  [[nodiscard]] double g(const VectorXd& x) const {
    const double s = (x - centre).squaredNorm() - radius * radius;
    return outside ? s : -s;
  }
  [[nodiscard]] VectorXd gradient(const VectorXd& x) const { return (outside ? 2.0 : -2.0) * (x - centre); }
};

/// Minimise |x − x₀|² subject to ball constraints, given as priority levels above the data level.
struct BallProblem {
  VectorXd target;                      // x₀
  std::vector<std::vector<Ball>> levels;  // constraint levels, highest priority first

  [[nodiscard]] int dof() const { return static_cast<int>(target.size()); }

  void linearise(const VectorXd& x, std::vector<js::Task>& out) const {
    out.clear();
    for (const std::vector<Ball>& level : levels) {
      js::Task t{"balls", js::TaskKind::kInequality, MatrixXd(level.size(), dof()), VectorXd(level.size())};
      for (std::size_t r = 0; r < level.size(); ++r) {
        t.jacobian.row(static_cast<Eigen::Index>(r)) = level[r].gradient(x).transpose();
        t.error(static_cast<Eigen::Index>(r)) = level[r].g(x);
      }
      out.push_back(std::move(t));
    }
    out.push_back(equality(MatrixXd::Identity(dof(), dof()), target - x, "data"));
  }

  /// Runs solve() from `start`; x is left at the solver's result.
  js::SolveResult solve(VectorXd& x, const js::SolverParams& params, js::StepRule rule = js::StepRule::kPriority,
                        int* applied = nullptr) const {
    const js::Problem p{dof(), [&](std::vector<js::Task>& l) { linearise(x, l); },
                        [&](const VectorXd& d) {
                          x += d;
                          if (applied != nullptr) ++*applied;
                        }};
    return js::solve(p, params, rule);
  }

  /// SLSQP from `start` (every level's constraints are simply constraints).
  [[nodiscard]] VectorXd slsqp(const VectorXd& start) const {
    nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(dof()));
    auto objective = [](const std::vector<double>& x, std::vector<double>& grad, void* data) {
      const VectorXd& x0 = static_cast<const BallProblem*>(data)->target;
      double f = 0.0;
      for (std::size_t i = 0; i < x.size(); ++i) {
        const double d = x[i] - x0(static_cast<Eigen::Index>(i));
        f += d * d;
        if (!grad.empty()) grad[i] = 2.0 * d;
      }
      return f;
    };
    auto constraint = [](const std::vector<double>& x, std::vector<double>& grad, void* data) {
      const Ball& b = *static_cast<const Ball*>(data);
      const VectorXd xv = Eigen::Map<const VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
      if (!grad.empty()) Eigen::Map<VectorXd>(grad.data(), static_cast<Eigen::Index>(grad.size())) = -b.gradient(xv);
      return -b.g(xv);  // NLopt: fc(x) ≤ 0
    };
    opt.set_min_objective(objective, const_cast<BallProblem*>(this));
    for (const std::vector<Ball>& level : levels) {
      for (const Ball& b : level) opt.add_inequality_constraint(constraint, const_cast<Ball*>(&b), 1e-12);
    }
    opt.set_xtol_rel(1e-12);
    opt.set_ftol_rel(1e-15);
    opt.set_maxeval(100000);
    std::vector<double> x(start.data(), start.data() + start.size());
    double f = 0.0;
    try {
      opt.optimize(x, f);
    } catch (const nlopt::roundoff_limited&) {
      // x holds the best point found; tolerances this tight end here sometimes.
    }
    return Eigen::Map<const VectorXd>(x.data(), static_cast<Eigen::Index>(x.size()));
  }
};

/// Small target and margin, so the solver's optimum is shifted by only ≈ target / |∇g| from the
/// boundary SLSQP ends on.
js::SolverParams comparison_params() {
  js::SolverParams p;
  p.inequality_target = 1e-6;
  p.max_iterations = 200;
  return p;
}

// Tolerance of the comparisons with SLSQP: the solver's point lies ≈ inequality_target / |∇g|
// = 1e-6 / 2 inside each active constraint (|∇g| = 2r, r ≈ 1), SLSQP's on the boundary; both
// stop within ≲ 1e-7 of their own optimum. 1e-5 leaves a factor 20 for curvature and SLSQP's
// constraint tolerance.
constexpr double kSlsqpTolerance = 1e-5;

TEST(SolveAgainstSlsqp, ClosestPointOutsideTheUnitDisc) {
  const BallProblem problem{Eigen::Vector2d(0.3, 0.2), {{Ball{Eigen::Vector2d::Zero(), 1.0, true}}}};
  const js::SolverParams params = comparison_params();
  const VectorXd optimum = problem.slsqp(Eigen::Vector2d(0.5, 0.5));
  EXPECT_LT((optimum - problem.target.normalized()).norm(), 1e-6);  // NLopt agrees with geometry
  for (const js::StepRule rule : {js::StepRule::kPriority, js::StepRule::kSimple}) {
    VectorXd x = problem.target;
    const js::SolveResult r = problem.solve(x, params, rule);
    EXPECT_EQ(r.outcome, js::Outcome::kConverged) << js::to_string(r.outcome);
    EXPECT_LT((x - optimum).norm(), kSlsqpTolerance) << x.transpose();
    EXPECT_GE(problem.levels[0][0].g(x), 0.0);
    ASSERT_EQ(r.unmet.size(), 2u);
    EXPECT_EQ(r.unmet[0], 0.0);
    EXPECT_NEAR(r.unmet[1], (problem.target - x).norm(), 1e-15);
    EXPECT_LT(r.last_step, params.step_tolerance);
  }
}

TEST(SolveAgainstSlsqp, BetweenTwoSpheresFromRandomStarts) {
  // Outside the unit ball at 0 and inside the unit ball at (1.2, 0, 0): the target's closest
  // feasible point is on the circle where the spheres meet (x₁ = 0.6, radius 0.8).
  const Ball out{Eigen::Vector3d::Zero(), 1.0, true}, in{Eigen::Vector3d(1.2, 0.0, 0.0), 1.0, false};
  const Eigen::Vector3d target(-0.3, 0.6, 0.2);
  const Eigen::Vector3d on_circle = Eigen::Vector3d(0.6, 0.0, 0.0) + 0.8 * Eigen::Vector3d(0.0, 0.6, 0.2).normalized();
  const js::SolverParams params = comparison_params();
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> uniform(-1.5, 1.5);
  for (const bool same_level : {true, false}) {
    BallProblem problem{target, {}};
    if (same_level) {
      problem.levels = {{out, in}};
    } else {
      problem.levels = {{out}, {in}};
    }
    for (int k = 0; k < 8; ++k) {
      VectorXd start = Eigen::Vector3d(uniform(rng) + 0.6, uniform(rng), uniform(rng));
      const VectorXd optimum = problem.slsqp(start);
      EXPECT_LT((optimum - on_circle).norm(), 1e-6) << "SLSQP from " << start.transpose();
      VectorXd x = start;
      const js::SolveResult r = problem.solve(x, params);
      EXPECT_EQ(r.outcome, js::Outcome::kConverged) << js::to_string(r.outcome) << " from " << start.transpose();
      EXPECT_LT((x - optimum).norm(), kSlsqpTolerance) << "from " << start.transpose() << " to " << x.transpose();
      EXPECT_GE(out.g(x), 0.0);
      EXPECT_GE(in.g(x), 0.0);
    }
  }
}

TEST(SolveAgainstSlsqp, ConstraintLetsGoOfAPoseTheDataPullsInside) {
  // The target is feasible and no constraint binds there, but every start violates the first
  // constraint: the solver pushes the pose out, then must let the constraint go (not slide along
  // its boundary) to reach the target, as SLSQP does.
  const Ball out{Eigen::Vector3d::Zero(), 1.0, true}, in{Eigen::Vector3d(1.2, 0.0, 0.0), 1.0, false};
  const BallProblem problem{Eigen::Vector3d(1.5, 0.3, 0.0), {{out, in}}};
  const js::SolverParams params = comparison_params();
  std::mt19937_64 rng(18);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  for (int k = 0; k < 5; ++k) {
    VectorXd x = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));  // inside the unit ball
    const VectorXd optimum = problem.slsqp(x);
    EXPECT_LT((optimum - problem.target).norm(), 1e-6);
    const js::SolveResult r = problem.solve(x, params);
    EXPECT_EQ(r.outcome, js::Outcome::kConverged) << js::to_string(r.outcome);
    EXPECT_LT((x - optimum).norm(), kSlsqpTolerance) << x.transpose();
  }
}

TEST(SolveConflict, HigherPriorityConstraintIsTheOneMet) {
  // Outside the unit disc (level 0) and inside the disc of radius 0.3 (level 1): incompatible.
  const Ball out{Eigen::Vector2d::Zero(), 1.0, true}, in{Eigen::Vector2d::Zero(), 0.3, false};
  // (Priority rule only: kSimple stacks both constraint levels as one, without priorities.)
  const BallProblem problem{Eigen::Vector2d(0.1, 0.1), {{out}, {in}}};
  {
    VectorXd x = Eigen::Vector2d(0.5, 0.2);
    const js::SolveResult r = problem.solve(x, {});
    EXPECT_TRUE(r.outcome == js::Outcome::kConflict || r.outcome == js::Outcome::kIterationLimit)
        << js::to_string(r.outcome);
    EXPECT_TRUE(x.allFinite());
    ASSERT_EQ(r.unmet.size(), 3u);
    EXPECT_EQ(r.unmet[0], 0.0);
    EXPECT_NEAR(r.unmet[1], 1.0 - 0.09, 1e-3);  // held at |x|² ≈ 1
    EXPECT_GE(out.g(x), 0.0);
  }
  // Same row in reverse priority: the other one wins.
  const BallProblem reversed{Eigen::Vector2d(0.1, 0.1), {{in}, {out}}};
  VectorXd x = Eigen::Vector2d(0.5, 0.2);
  const js::SolveResult r = reversed.solve(x, {});
  EXPECT_TRUE(r.outcome == js::Outcome::kConflict || r.outcome == js::Outcome::kIterationLimit);
  EXPECT_GE(in.g(x), 0.0);
  EXPECT_GT(r.unmet[1], 0.5);
}

TEST(SolveConflict, IncompatibleConstraintsOnOneLevelGiveACompromiseNeverNaN) {
  const Ball out{Eigen::Vector2d::Zero(), 1.0, true}, in{Eigen::Vector2d::Zero(), 0.3, false};
  const BallProblem problem{Eigen::Vector2d(0.1, 0.1), {{out, in}}};
  VectorXd x = Eigen::Vector2d(0.5, 0.2);
  const js::SolveResult r = problem.solve(x, {});
  EXPECT_TRUE(r.outcome == js::Outcome::kConflict || r.outcome == js::Outcome::kIterationLimit)
      << js::to_string(r.outcome);
  EXPECT_TRUE(x.allFinite());
  ASSERT_EQ(r.unmet.size(), 2u);
  EXPECT_GT(r.unmet[0], 0.1);  // neither is met: the least-squares compromise between the two
  for (const js::LevelReport& l : r.levels) EXPECT_TRUE(std::isfinite(l.residual));
}

// ---------------------------------------------------------------------------------------------
// 10. Outcomes

TEST(SolveOutcomes, SolvedProblemConvergesWithoutApplyingAStep) {
  // Inactive inequality, met equality, zero data error.
  const Eigen::Vector2d x0(0.2, -0.4);
  const BallProblem problem{x0, {{Ball{Eigen::Vector2d::Zero(), 0.1, true}}}};
  VectorXd x = x0;
  int applied = 0;
  const js::SolveResult r = problem.solve(x, {}, js::StepRule::kPriority, &applied);
  EXPECT_EQ(r.outcome, js::Outcome::kConverged);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(applied, 0);
  EXPECT_EQ(r.last_step, 0.0);
  ASSERT_EQ(r.unmet.size(), 2u);
  EXPECT_EQ(r.unmet[0], 0.0);
  EXPECT_EQ(r.unmet[1], 0.0);
  // A linear problem is solved by its first step, converging after one iteration.
  VectorXd y = Eigen::Vector2d(0.0, -0.2);
  const js::SolveResult r1 = problem.solve(y, {}, js::StepRule::kPriority, &applied);
  EXPECT_EQ(r1.outcome, js::Outcome::kConverged);
  EXPECT_EQ(r1.iterations, 1);
  EXPECT_EQ(applied, 1);
}

TEST(SolveOutcomes, IterationLimit) {
  const BallProblem problem{Eigen::Vector2d(0.3, 0.2), {{Ball{Eigen::Vector2d::Zero(), 1.0, true}}}};
  js::SolverParams params;
  params.max_iterations = 1;
  VectorXd x = problem.target;
  int applied = 0;
  js::SolveResult r = problem.solve(x, params, js::StepRule::kPriority, &applied);
  EXPECT_EQ(r.outcome, js::Outcome::kIterationLimit);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(applied, 1);
  EXPECT_GT(r.last_step, params.step_tolerance);
  EXPECT_LE(r.last_step, params.max_step);
  ASSERT_EQ(r.unmet.size(), 2u);
  EXPECT_NEAR(r.unmet[0], std::max(0.0, -problem.levels[0][0].g(x)), 1e-15);  // at the final pose
  // The first step is capped: the linearised push out of the disc is ≈ 1.2 long.
  EXPECT_NEAR((x - problem.target).norm(), params.max_step, 1e-12);
  params.max_iterations = 0;
  x = problem.target;
  r = problem.solve(x, params);
  EXPECT_EQ(r.outcome, js::Outcome::kIterationLimit);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(x, problem.target);
}

TEST(SolveOutcomes, Names) {
  EXPECT_STREQ(js::to_string(js::Outcome::kConverged), "converged");
  EXPECT_STREQ(js::to_string(js::Outcome::kIterationLimit), "iteration-limit");
  EXPECT_STREQ(js::to_string(js::Outcome::kConflict), "conflict");
  EXPECT_STREQ(js::to_string(js::Outcome::kInvalidInput), "invalid-input");
}

}  // namespace

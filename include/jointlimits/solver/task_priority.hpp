#pragma once
/// @file
/// Task-priority damped least squares (Baerlocher and Boulic 2004; Herda et al. 2004, §5.1).
///
/// A problem is an ordered list of priority levels, each a task linearised at the current
/// configuration: a Jacobian J (m × n, n the configuration's tangent dimension) and an error.
/// One step solves the levels in order; level i moves only in the null space of levels 0 … i−1:
///
///   Δθ_i = Δθ_{i−1} + (J_i P_{i−1})^{+λ_i} (e_i − J_i Δθ_{i−1}),
///   P_i  = P_{i−1} − (J_i P_{i−1})^+ (J_i P_{i−1}),          P_{−1} = I,
///
/// with A^{+λ} = Aᵀ (A Aᵀ + λ² I)^{−1} = (AᵀA + λ² I)^{−1} Aᵀ the damped pseudo-inverse and A^+ the
/// undamped, rank-revealing one (singular values below `rank_tolerance` × the largest, or below
/// `rank_tolerance` absolutely, count as zero). A level with more rows than n (a data term of n
/// residuals) uses the second form, so no m × m matrix is ever formed.
///
/// Damping (Maciejewski and Klein 1988; Nakamura and Hanafusa 1986): per level, with σ_min the
/// smallest singular value of J_i P_{i−1} among those the projector keeps,
///   λ² = 0                                        if σ_min ≥ ε,
///   λ² = (1 − (σ_min / ε)²) λ_max²                otherwise,
/// with ε = `singular_region` and λ_max = `max_damping`; `min_damping` is added (λ² ≥ min²) so a
/// data term stays Levenberg-Marquardt-regularised.
///
/// Inequality tasks hold one constraint value g_r(θ) per row, satisfied when g_r ≥ 0. An active
/// row asks for J_r Δθ = `inequality_target` − g_r (so a pushed pose ends strictly inside, by
/// inequality_target > 0), inactive rows are dropped for this step. A row is active when the step
/// without it would leave its linearised value g_r + J_r Δθ below the target; the active rows are
/// found by clamping (Baerlocher and Boulic 2004): the step is solved with no inequality row, then
/// again with the row it leaves farthest below the target added (highest level first), until it
/// leaves none there (rows are never removed within a step). So a violated row nothing pushes out
/// is pushed to the target, a row the lower levels push into holds wherever it starts, and a row
/// they pull inside lets go. `inequality_target` ≥ 0.
///
/// Everything here is deterministic and allocation-light; no function aborts, none returns NaN.
/// Non-finite inputs are reported by a value (Outcome::kInvalidInput), not by an exception, so a
/// tracker can go on with the next frame.

#include <functional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace jointlimits::solver {

enum class TaskKind {
  kEquality,    ///< J Δθ = e
  kInequality,  ///< g(θ) ≥ 0 per row; `error` holds g(θ)
};

/// One priority level linearised at the current configuration.
struct Task {
  std::string name;  ///< for reports
  TaskKind kind = TaskKind::kEquality;
  Eigen::MatrixXd jacobian;  ///< m × n
  /// Equality: the wanted change e (J Δθ = e). Inequality: the constraint values g(θ).
  Eigen::VectorXd error;
};

struct SolverParams {
  double singular_region = 1e-2;    ///< ε of the damping rule
  double max_damping = 1e-1;        ///< λ_max
  double min_damping = 0.0;         ///< λ floor (0: pure Gauss-Newton where well conditioned)
  double rank_tolerance = 1e-9;     ///< relative and absolute singular-value cut-off of A^+
  double inequality_target = 5e-4;  ///< active rows aim at g = this
  double max_step = 0.5;            ///< |Δθ|₂ cap per iteration (radians); the step is scaled down
  int max_iterations = 50;
  double step_tolerance = 1e-7;     ///< converged when |Δθ|₂ below this …
  double task_tolerance = 1e-6;     ///< … and every required task is met within this
  /// The priority rule's diagnostics (priority_step, and step() and solve() with kPriority,
  /// or with no levels): the projector P and the σ_min of a lowest level solved by Cholesky (an
  /// eigenvalue solve). false leaves StepResult::projector empty (0 × 0) and that σ_min 0; Δθ
  /// and every other report are the same (but a failed eigenvalue solve, which with true gives
  /// an empty step, is not noticed). The simple rule's projector is part of its step and is
  /// always computed. About 4 % of a projection's instructions (docs/solver.md).
  bool diagnostics = true;
};

/// What one level did in one step.
struct LevelReport {
  int active_rows = 0;    ///< rows taken (all for an equality; the active ones of an inequality)
  int rank = 0;           ///< rank of J_i P_{i−1} (undamped, rank-revealing)
  double damping = 0.0;   ///< λ used
  double sigma_min = 0.0; ///< smallest kept singular value of J_i P_{i−1} (0 when rank 0)
  /// |e_i − J_i Δθ_i| after this level's step, over the active rows: what the level could not
  /// reach in the null space of the levels above it (its linearised conflict).
  double residual = 0.0;
};

struct StepResult {
  Eigen::VectorXd delta;  ///< Δθ over all levels (n); before the max_step cap
  std::vector<LevelReport> levels;
  Eigen::MatrixXd projector;  ///< P after the last level (n × n); empty when !SolverParams::diagnostics
};

/// One step of the recursive task-priority scheme over `levels` (highest priority first).
/// Every task's Jacobian must have n columns and as many rows as its error; a mismatch or a
/// non-finite entry gives an empty delta (size 0) and no levels.
[[nodiscard]] StepResult priority_step(std::span<const Task> levels, int n, const SolverParams& params = {});

/// The paper's simpler two-level step: Δθ = J_C^+ C + (I − J_C^+ J_C) Δθ_0, with C the active
/// constraint rows (as priority_step's inequality rows: C = inequality_target − g), J_C their
/// Jacobian (undamped, rank-revealing pseudo-inverse), and Δθ_0 the data term's damped
/// least-squares step taken alone (not in the constraints' null space): the data step is
/// projected afterwards instead of being solved inside the null space. `constraint` may be an
/// equality or an inequality task; `data` is an equality task.
[[nodiscard]] StepResult simple_step(const Task& constraint, const Task& data, int n, const SolverParams& params = {});

enum class Outcome {
  kConverged,       ///< step below tolerance and every required task met
  kIterationLimit,  ///< max_iterations reached first
  kConflict,        ///< steps stalled while a required task is still unmet (tasks incompatible)
  kInvalidInput,    ///< a task was malformed or non-finite
};

[[nodiscard]] const char* to_string(Outcome o);

/// Which tasks must be met for convergence: every inequality task, and every equality task
/// except the last level (the lowest priority is a least-squares objective, not a requirement).
struct SolveResult {
  Outcome outcome = Outcome::kIterationLimit;
  int iterations = 0;           ///< steps applied
  double last_step = 0.0;       ///< |Δθ|₂ of the last step (after the cap)
  std::vector<LevelReport> levels;  ///< of the last step
  /// Per level, the unmet amount at the end: inequality: the largest violation max(0, −g);
  /// equality: |e|. (The last level's is its remaining residual, not a failure.)
  std::vector<double> unmet;
};

/// The problem, as callbacks: linearise() fills the levels at the current configuration (it may
/// resize the vector; the number of levels must stay the same across calls), apply(Δθ) moves
/// the configuration by a tangent step (a retraction: ball joints by local rotation increments).
struct Problem {
  int dof = 0;  ///< n
  std::function<void(std::vector<Task>& levels)> linearise;
  std::function<void(const Eigen::VectorXd& delta)> apply;
};

enum class StepRule {
  kPriority,  ///< priority_step over all levels
  kSimple,    ///< simple_step: every level but the last stacked as one constraint, the last as data
};

/// One step by the rule: priority_step over the levels, or (kSimple) simple_step with every
/// level but the last stacked as one constraint (each level's active rows chosen by clamping)
/// and the last as data. Malformed input gives an empty delta, as priority_step.
[[nodiscard]] StepResult step(std::span<const Task> levels, int n, const SolverParams& params, StepRule rule);

/// Iterates linearise → step → apply until converged, stalled or out of iterations. The
/// configuration is left where the last step put it; a final linearise() produces `unmet`.
[[nodiscard]] SolveResult solve(const Problem& problem, const SolverParams& params = {}, StepRule rule = StepRule::kPriority);

}  // namespace jointlimits::solver

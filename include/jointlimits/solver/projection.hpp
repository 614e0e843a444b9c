#pragma once
/// @file
/// Projection onto the valid set: an impossible pose becomes a possible one close to it
/// (docs/solver.md).
///
/// For one frame (the poses of some joints of a model):
/// 1. **Valid frames come back unchanged** (bit for bit).
/// 2. **Seeding.** Each invalid joint, parents first, is moved to a valid pose near it: towards
///    each of its `seed_candidates` nearest primitive centres (nanoflann k-d trees over the
///    joint's own field; a centre is inside its own field, F ≥ iso, unless the index had to
///    move it onto the rotations, which is decided once per centre with the projector), the
///    first valid point of the geodesic (slerp for 3 DOF, a straight segment for angles, the
///    shorter way round each) is found by bisection, and the nearest of those is kept (a later
///    candidate is first checked at the best distance found so far, and passed over when
///    invalid there). For a coupled child, candidates must also
///    satisfy the limit conditioned on the (seeded) parent, and the first ones are the centres
///    of the keyframe that holds there (a k-d tree per keyframe, built with the projector). A
///    1-DOF interval is clamped to its nearer end, the shorter way round.
///    The seed is needed because F and its gradient vanish outside the primitives' support.
/// 3. **Refinement.** Task-priority steps (solver::priority_step, or simple_step with
///    StepRule::kSimple) start from the seed: the limits as inequality levels
///    (solver/limit_tasks.hpp) above a data level that pulls every joint back towards its input
///    pose (ball joints: log(q_in⁻¹ q), with the right Jacobian inverse; angles: their
///    difference). A step is kept only if every joint stays inside its support and a merit
///    (distance + violation in radians) falls, else it is halved; it stops when an iteration
///    gains less than `min_progress`. An invalid last iterate (a slide along the curved
///    boundary ends just outside it) is pulled back by up to two priority steps of the limit
///    levels alone (every row below the target pushed to it, by the damped least-norm change),
///    unless the best valid iterate met on the way is nearer; if that fails, it is bisected back
///    towards the best valid iterate. This slides the seed along the boundary to a
///    locally nearest valid pose (docs/solver.md).
/// 4. **The result** is the refined pose when it is valid and not farther than the seed (summed
///    displacement), else the seed. A frame no candidate can make valid (no seed found) comes
///    back unchanged with made_valid = false.
///
/// Displacement is measured per joint: the rotation angle between input and output for 3 DOF,
/// the Euclidean norm of the angle changes otherwise, each the shorter way round (radians).
/// Angles are periodic (docs/conventions.md): nearest centres, geodesics and the data level use
/// their differences wrapped to [−π, π]. A limit's field is not periodic, so a moved angle is
/// expressed near the limit's own data (the geodesic ends at a centre of the field, and steps
/// continue from there): the input's representative when the move does not cross ±π, else the
/// one a turn away, which may lie just past ±π where the limit's range does.

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/model.hpp"
#include "jointlimits/solver/limit_tasks.hpp"
#include "jointlimits/solver/task_priority.hpp"

namespace jointlimits::solver {

struct ProjectionParams {
  /// Solver settings. The defaults differ from SolverParams' in the inequality target, in field
  /// units here (F − iso): a held row aims at 0.1, a few hundredths of a degree inside the
  /// boundary for typical field slopes; and in the iteration budget (see docs/solver.md).
  SolverParams solver = default_solver();
  int seed_candidates = 4;   ///< nearest primitive centres tried per invalid joint
  int bisection_steps = 20;  ///< per candidate geodesic
  bool refine = true;        ///< false: return the seed (no solver)
  /// The refinement stops after an iteration that lowers its merit (radians, docs/solver.md) by
  /// less than this.
  double min_progress = 1e-4;
  /// The line search halves a step that does not lower the merit up to this many times, then
  /// ends the refinement (6: down to 1/64 of the step it started from; docs/solver.md has the
  /// trade-off measured). At most 60.
  int max_halvings = 6;
  StepRule rule = StepRule::kPriority;

  [[nodiscard]] static SolverParams default_solver() {
    SolverParams p;
    p.inequality_target = 0.1;
    p.max_iterations = 10;
    p.max_step = 0.3;
    p.step_tolerance = 1e-6;
    p.task_tolerance = 1e-6;
    p.min_damping = 1e-6;
    p.diagnostics = false;  // the refinement reads Δθ only
    return p;
  }
};

struct FrameProjection {
  std::vector<limits::JointPose> poses;  ///< in the order given; unchanged when was_valid
  std::vector<double> moved;             ///< per joint, radians (see file comment)
  bool was_valid = false;
  bool made_valid = false;  ///< the output is valid (true when was_valid)
  bool seeded = false;      ///< some joint needed a seed
  bool refined = false;     ///< the solver's result was kept (else the seed, when seeded)
  /// The output is the refinement's, whose last iterate was invalid and was pulled back inside.
  bool pulled_back = false;
  Outcome outcome = Outcome::kConverged;  ///< of the solver (kConverged when not run)
  int iterations = 0;
};

/// Projects frames of a fixed set of joints. Immutable after construction; project() may be
/// called from several threads at once.
class Projector {
 public:
  /// @throws InvalidInputError if a joint is not in the model, is repeated, or joints is empty,
  ///         or a parameter is out of range (seed_candidates < 1, bisection_steps < 1,
  ///         min_progress < 0, max_halvings outside [0, 60]).
  Projector(const limits::JointLimitModel& model, std::vector<std::string> joints, ProjectionParams params = {});
  ~Projector();
  Projector(Projector&&) noexcept;
  Projector& operator=(Projector&&) noexcept;

  [[nodiscard]] const std::vector<std::string>& joints() const;
  [[nodiscard]] const LimitTasks& tasks() const;

  /// @throws InvalidInputError if poses.size() != joints().size(), a pose has the wrong DOF, or
  ///         a pose is not finite.
  [[nodiscard]] FrameProjection project(std::span<const limits::JointPose> poses) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The levels of one refinement step at `poses`, as Projector's refinement hands them to the
/// solver: the limit levels of `tasks` (LimitTasks::linearise), then an equality level of
/// tasks.dof() rows pulling every joint towards `input` (log(input⁻¹ pose) with the right Jacobian
/// inverse for 3 DOF, the angle differences wrapped to [−π, π] for angles). Both spans hold one
/// pose per joint of `tasks`. (Projector normalises the input's rotations first; pass unit
/// rotations for the same bits.) For benchmarks and tests of the step alone.
/// @throws InvalidInputError if a span's size or a pose's DOF does not match the joints (`levels`
///         is left as it was when the input is refused).
void linearise_projection(const LimitTasks& tasks, std::span<const limits::JointPose> poses, std::span<const limits::JointPose> input,
                          std::vector<Task>& levels);

/// Per-frame results of projecting a table.
struct TableProjection {
  io::PoseTable table;  ///< the input's columns and frame numbers, projected poses
  std::vector<std::string> joints;  ///< table joints the model knows (projected), table order
  std::vector<std::string> ignored; ///< table joints the model does not know (copied as they are)
  /// joints × frames radians moved; NaN where the joint is unknown in the frame.
  Eigen::MatrixXd moved;
  std::vector<FrameProjection> frames;  ///< poses cleared (they are in `table`)
  unsigned threads = 1;                 ///< threads the frames were projected on
};

/// Projects every frame of a table (frames in parallel, core/parallel.hpp: on the hardware
/// threads, at most `threads` when it is not 0, one per 64 frames). A frame's unknown joints stay unknown and are left out of
/// its projection; their coupled children are then constrained by their own limit only.
/// The frames are projected in an order that keeps consecutive ones near each other in the
/// joint space (a Morton curve over the first known joint's field coordinates), so that a table
/// of unordered poses reads the model from the caches more often. Each frame's result is the
/// one Projector::project gives it alone, bit for bit, whatever the order.
/// @throws InvalidInputError if a table joint has a different DOF in the model, or no table
///         joint is in the model.
[[nodiscard]] TableProjection project_table(const limits::JointLimitModel& model, const io::PoseTable& table,
                                            const ProjectionParams& params = {}, unsigned threads = 0);

}  // namespace jointlimits::solver

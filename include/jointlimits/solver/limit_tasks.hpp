#pragma once
/// @file
/// Joint limits as task-priority constraints (Herda et al. 2004, §5.1): for a set of joints of a
/// JointLimitModel, the inequality levels of solver::priority_step, highest priority first.
///
/// - **Levels follow the hierarchy.** Level 0 holds the joints whose parent is not among the
///   joints solved (or that have none): one row each, g = F(θ) − iso of the joint's own limit.
///   Level d holds the joints whose parent is at level d − 1, two rows each: the own limit and
///   the limit conditioned on the parent (limits::Coupling), g = F(c | p) − iso. A child's
///   constraint is thus solved in the null space of its parent's.
/// - **Tangent layout.** Joint j owns columns offset(j) … offset(j) + dof(j) − 1: a 3-DOF joint
///   the right-perturbation increment δ of q ⊗ exp(δ) (ball joints move by local rotation
///   increments: no Euler gimbal lock), a 1- or 2-DOF joint its angles.
/// - **Jacobians** come from the field gradients (JointLimit::evaluate's tangent gradient, and
///   for a conditioned row the gradients in both the child's and the parent's coordinates).
///   Units: field units per radian. Outside every primitive's support F = 0 and the gradient is
///   0, so a constraint there cannot be linearised usefully: solver::Projector seeds such joints
///   first.
///
/// A LimitTasks is immutable after construction and may be used from several threads.

#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/limits/model.hpp"
#include "jointlimits/solver/task_priority.hpp"

namespace jointlimits::solver {

class LimitTasks {
 public:
  /// @param joints  the joints of the configuration, in the order of the poses passed later.
  /// @throws InvalidInputError if a joint is not in the model or is repeated, or joints is empty.
  LimitTasks(const limits::JointLimitModel& model, std::vector<std::string> joints);

  [[nodiscard]] const std::vector<std::string>& joints() const { return joints_; }
  [[nodiscard]] int dof() const { return dof_total_; }                   ///< tangent dimension n
  [[nodiscard]] int joint_dof(std::size_t j) const { return dof_[j]; }
  [[nodiscard]] int offset(std::size_t j) const { return offset_[j]; }
  [[nodiscard]] int levels() const { return static_cast<int>(by_level_.size()); }
  /// The level of joint j (0 = highest priority).
  [[nodiscard]] int level_of(std::size_t j) const { return level_[j]; }
  /// Index (into joints()) of joint j's parent when its coupling is used, else −1.
  [[nodiscard]] int parent_of(std::size_t j) const { return parent_[j]; }
  [[nodiscard]] const limits::JointLimit& limit(std::size_t j) const { return *limit_[j]; }
  /// Joint j's coupling to its parent when parent_of(j) ≥ 0, else nullptr.
  [[nodiscard]] const limits::Coupling* coupling(std::size_t j) const { return parent_[j] >= 0 ? coupling_[j] : nullptr; }

  /// Fills out[0 … levels() − 1] (resizing `out` to at least levels()) with the inequality
  /// tasks at `poses` (one per joint, in joints() order).
  /// @throws InvalidInputError if poses.size() != joints().size() or a pose has the wrong DOF.
  void linearise(std::span<const limits::JointPose> poses, std::vector<Task>& out) const;

  /// poses ← poses ⊕ delta: q ⊗ exp(δ) for 3-DOF joints (renormalised), angles + δ otherwise.
  void apply(std::span<limits::JointPose> poses, const Eigen::VectorXd& delta) const;

  /// The smallest g = F − iso over joint j's rows (own, and conditioned when its parent is
  /// solved too) at `poses`: the joint is valid when it is ≥ 0.
  [[nodiscard]] double margin(std::span<const limits::JointPose> poses, std::size_t j) const;
  /// For a test g + iso ≥ `alive` on the margin g: margin(poses, j) when the own limit's g passes
  /// that test; otherwise the own limit's g, without evaluating the conditioned one (it is ≥ the
  /// margin, and fails the test as the margin does). So the test decides the same either way.
  [[nodiscard]] double margin(std::span<const limits::JointPose> poses, std::size_t j, double alive) const;
  /// margin(poses, j) ≥ 0, evaluating the conditioned limit only when the own limit holds.
  [[nodiscard]] bool valid(std::span<const limits::JointPose> poses, std::size_t j) const;
  /// Every joint valid.
  [[nodiscard]] bool valid(std::span<const limits::JointPose> poses) const;
  /// valid(poses, j) for a coupled joint j at pose `child`, its parent held where `conditioned`
  /// was made (coupling(j)->at(parent pose)): the same rule, for searches that move j alone.
  [[nodiscard]] bool valid(const limits::JointPose& child, std::size_t j, const limits::ConditionedLimit& conditioned) const;

 private:
  std::vector<std::string> joints_;
  std::vector<const limits::JointLimit*> limit_;
  std::vector<const limits::Coupling*> coupling_;  // used only when parent_[j] ≥ 0
  std::vector<int> dof_, offset_, level_, parent_;
  std::vector<std::vector<int>> by_level_;
  int dof_total_ = 0;
};

/// The right Jacobian inverse of SO(3)'s log: for q = q₀ ⊗ exp(φ), log(q₀⁻¹ ⊗ q ⊗ exp(δ)) ≈ φ +
/// J_r⁻¹(φ) δ. Used by distance (data) terms on ball joints.
[[nodiscard]] Eigen::Matrix3d right_jacobian_inverse(const Eigen::Vector3d& phi);

}  // namespace jointlimits::solver

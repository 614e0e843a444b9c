#pragma once
/// @file
/// The joint limit of one joint (a whole model: limits/model.hpp).
///
/// A joint has 1, 2 or 3 degrees of freedom:
///   - 1 DOF: an interval [lower, upper] on one Euler angle (radians);
///   - 2 DOF: an implicit field over two Euler angles (a1, a2) of an explicit sequence;
///   - 3 DOF: an implicit field over the (qx, qy, qz) embedding of the canonical quaternion of
///     the child segment in its parent segment (w ≥ 0), so F(q) == F(−q).
/// Each evaluation says whether the pose is valid, by how much (value − iso ≥ 0 inside) and in
/// which direction the boundary lies (the gradient of the value).
///
/// Thread-safety: a JointLimit is immutable once built; const methods may run
/// concurrently.

#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "jointlimits/field/implicit_field.hpp"
#include "jointlimits/rotation/euler.hpp"

namespace jointlimits::limits {

enum class JointKind { kInterval, kEulerField, kQuaternionField };

/// The name used in files: "interval", "euler_field", "quaternion_field".
[[nodiscard]] const char* kind_name(JointKind k);

struct Interval {
  double lower = 0.0;  ///< radians
  double upper = 0.0;  ///< radians, ≥ lower
};

/// Result of evaluating one joint's limit at one pose.
struct JointEvaluation {
  /// Field value F (fields), or the signed distance in radians to the nearer bound (interval,
  /// positive inside).
  double value = 0.0;
  double iso = 0.0;    ///< valid iff value ≥ iso (fields: FieldParams::iso; interval: 0)
  bool valid = false;
  /// ∂value/∂coordinates, first dof() entries used: for 3 DOF the tangent gradient with respect
  /// to a right perturbation q ⊗ exp(δ) (δ in radians, child frame); for 1 and 2 DOF with
  /// respect to the Euler angles. Points towards the inside of the valid set.
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  [[nodiscard]] double margin() const { return value - iso; }
};

/// One joint's pose: a rotation of the child segment in its parent for 3-DOF joints, or dof()
/// Euler angles (radians, in the joint's sequence) for 1- and 2-DOF joints.
struct JointPose {
  int dof = 3;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  ///< used when dof == 3
  Eigen::Vector2d angles = Eigen::Vector2d::Zero();              ///< first dof entries used otherwise

  [[nodiscard]] static JointPose of_rotation(const Eigen::Quaterniond& q) { return {3, q, Eigen::Vector2d::Zero()}; }
  [[nodiscard]] static JointPose of_angle(double a1) { return {1, Eigen::Quaterniond::Identity(), {a1, 0.0}}; }
  [[nodiscard]] static JointPose of_angles(double a1, double a2) { return {2, Eigen::Quaterniond::Identity(), {a1, a2}}; }
  /// The point of the pose in the joint's field coordinates: the (qx, qy, qz) embedding of the
  /// canonical rotation for 3 DOF (rotation::embed, the same bits: normalised once), the angles
  /// (zero-padded) otherwise.
  [[nodiscard]] Eigen::Vector3d point() const;
};

class JointLimit {
 public:
  /// @throws InvalidInputError on an empty name, a non-finite or reversed interval, or a
  ///         sequence whose number of axes differs from the joint's DOF.
  static JointLimit interval(std::string name, rotation::EulerSequence sequence, Interval range);
  static JointLimit euler_field(std::string name, rotation::EulerSequence sequence, field::Field2 f);
  static JointLimit quaternion_field(std::string name, field::Field3 f);

  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] JointKind kind() const { return kind_; }
  [[nodiscard]] int dof() const;
  /// The Euler sequence of a 1- or 2-DOF joint (nullopt for 3 DOF).
  [[nodiscard]] const std::optional<rotation::EulerSequence>& sequence() const { return sequence_; }

  /// The threshold of evaluate(): the field's iso, or 0 for an interval.
  [[nodiscard]] double iso() const;

  [[nodiscard]] const Interval* as_interval() const { return std::get_if<Interval>(&data_); }
  [[nodiscard]] const field::Field2* as_field2() const { return std::get_if<field::Field2>(&data_); }
  [[nodiscard]] const field::Field3* as_field3() const { return std::get_if<field::Field3>(&data_); }

  /// 3-DOF joints. @throws InvalidInputError for other joints or a zero/non-finite quaternion.
  [[nodiscard]] JointEvaluation evaluate(const Eigen::Quaterniond& q_parent_child) const;
  /// 1- and 2-DOF joints: `angles` holds dof() angles in radians.
  /// @throws InvalidInputError for 3-DOF joints or a wrong number of angles.
  [[nodiscard]] JointEvaluation evaluate_angles(const Eigen::Ref<const Eigen::VectorXd>& angles) const;
  /// Either of the above, by the pose's DOF. @throws InvalidInputError if pose.dof != dof().
  [[nodiscard]] JointEvaluation evaluate(const JointPose& pose) const;
  /// The value alone (no gradient), as evaluate(pose).value.
  [[nodiscard]] double value(const JointPose& pose) const;

  /// The evaluation assembled from field samples the caller took itself (callers that batch
  /// several fields' lookups, limits::Coupling): a 3-DOF joint's sample at canonical.vec(),
  /// where canonical = rotation::canonicalize(q), or a 2-DOF joint's sample at its angles.
  /// Equal to evaluate() at the same pose.
  [[nodiscard]] JointEvaluation from_sample(const field::FieldSample<3>& s, const Eigen::Quaterniond& canonical) const;
  [[nodiscard]] JointEvaluation from_sample(const field::FieldSample<2>& s) const;

  /// Metadata of how the joint was learned (stored in the model file, not used in queries).
  field::VoxelReport learning;

 private:
  JointLimit() = default;
  std::string name_;
  JointKind kind_ = JointKind::kInterval;
  std::optional<rotation::EulerSequence> sequence_;
  std::variant<Interval, field::Field2, field::Field3> data_;
};

}  // namespace jointlimits::limits

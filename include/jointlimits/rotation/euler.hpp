#pragma once
/// @file
/// Euler angles that always travel with their sequence.
///
/// A sequence names one to three axes of rotation and whether they are intrinsic (axes that
/// move with the frame) or extrinsic (axes fixed in the parent). Written as a string, the
/// MuJoCo convention is used: lower case is intrinsic ("zy": first about z, then about the new
/// y), upper case is extrinsic ("ZY": first about the fixed Z, then about the fixed Y).
/// Angles are in radians and applied in the order written, so the intrinsic "zy" with angles
/// (a1, a2) is R = Rz(a1) · Ry(a2), and the extrinsic "ZY" is R = Ry(a2) · Rz(a1).

#include <array>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace jointlimits::rotation {

enum class Axis : int { X = 0, Y = 1, Z = 2 };

/// The unit vector of an axis.
[[nodiscard]] Eigen::Vector3d axis_vector(Axis a);

class EulerSequence {
 public:
  /// Parses "x", "zy", "zyx", "ZXZ", ... (1 to 3 letters, all lower or all upper case,
  /// consecutive axes distinct). @throws InvalidInputError naming the text otherwise.
  static EulerSequence parse(std::string_view text);

  [[nodiscard]] int size() const { return size_; }
  [[nodiscard]] Axis axis(int i) const { return axes_.at(static_cast<std::size_t>(i)); }
  [[nodiscard]] bool intrinsic() const { return intrinsic_; }
  /// The canonical string form, as accepted by parse().
  [[nodiscard]] std::string str() const;

  bool operator==(const EulerSequence&) const = default;

 private:
  std::array<Axis, 3> axes_{Axis::X, Axis::Y, Axis::Z};
  int size_ = 0;
  bool intrinsic_ = true;
};

/// Angles of a sequence (only the first seq.size() entries are used).
struct EulerAngles {
  EulerSequence sequence;
  Eigen::Vector3d angles = Eigen::Vector3d::Zero();
};

/// The rotation described by the angles.
[[nodiscard]] Eigen::Quaterniond to_quaternion(const EulerAngles& e);

/// Result of decomposing a rotation into a sequence.
struct EulerDecomposition {
  EulerAngles euler;
  /// For sequences of fewer than three axes, the geodesic angle (radians) between q and the
  /// nearest rotation the sequence can represent, which is what `euler` describes: 0 when q
  /// is exactly representable, at most π/2 for two axes and π for one. Always 0 for 3 axes.
  double residual = 0.0;
  /// True at a gimbal singularity of a three-axis sequence (middle angle ±90° for Tait-Bryan,
  /// 0 or 180° for proper Euler); then the last angle in the order written is set to 0 and
  /// the first absorbs the rotation. Always false for fewer axes.
  bool gimbal_lock = false;
};

/// Decomposes q into seq. Three-axis ranges: first and last angle in (−π, π]; middle angle in
/// [−π/2, π/2] (Tait-Bryan) or [0, π] (proper Euler). Two- and one-axis sequences return the
/// angles, in (−π, π], of the nearest representable rotation (for one axis, the twist of q
/// about it) and the distance to it as `residual`. For two axes (i, j) intrinsic, the
/// representable rotations are those with R(i, j) = 0 and the residual is asin |R(i, j)|
/// (R(j, i) for extrinsic); the angles of a representable rotation are unique.
/// @throws InvalidInputError for an empty sequence or a zero or non-finite q.
[[nodiscard]] EulerDecomposition from_quaternion(const EulerSequence& seq,
                                                 const Eigen::Quaterniond& q);

/// x modulo 2π, in (−π, π] (the range of from_quaternion's angles): an angle's canonical value,
/// or a difference of angles taken the shorter way round. Exact for every finite x (the same
/// value as std::remainder, with −π mapped to π); one comparison when x is already in range.
[[nodiscard]] double wrap_angle(double x);

}  // namespace jointlimits::rotation

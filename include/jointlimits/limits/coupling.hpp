#pragma once
/// @file
/// Hierarchical joint limits (Herda et al. 2004, §4.2): the limit of a child joint conditioned on
/// the pose of its parent joint. docs/hierarchy.md gives every rule and its measurements.
///
/// Keyframe voxels. The parent's coordinates (the (qx, qy, qz) embedding for a 3-DOF parent, its
/// Euler angles for 1 or 2 DOF) are cut into cubic keyframe voxels of width h, aligned with the
/// parent's own voxel grid (h = the parent's coarse voxel width / 2^depth). Each keyframe voxel
/// holds a child limit learned from the child poses recorded while the parent was inside it.
///
/// Borrowing. A keyframe voxel that saw fewer than `min_samples` child poses holds no limit of
/// its own: it uses the limit of its smallest ancestor (the voxel of half the depth's resolution
/// that contains it, and so on up to the root, the child's limit over every paired frame) that
/// saw enough.
///
/// Morphing. A parent point between keyframe centres gets the child value
///   F(c | p) = Σ_k w_k(p) F_k(c),
/// where k runs over the 2^d keyframe centres around p and w_k is the tensor product, over the
/// parent's axes, of plateau smoothstep weights of p's position t ∈ [0, 1] between two centres:
/// s(r) = 3r² − 2r³ with r = clamp((t − ¼)/½, 0, 1), so a keyframe alone holds within a quarter
/// spacing of its centre. The weights sum to 1 and are C¹ in p, so the child value is continuous
/// in both poses and differentiable in the parent's pose wherever the parent's coordinates are
/// (everywhere but the w = 0 tear of the embedding); the keyframe surfaces {F_k = iso} morph
/// linearly into each other. Outside the lattice the parent point is clamped to it.
///
/// A model (limits/model.hpp) requires the child's own limit as well: the hierarchy only
/// removes poses.
///
/// Thread-safety: immutable once built; const methods may run concurrently.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/field/params.hpp"
#include "jointlimits/limits/joint_limit.hpp"

namespace jointlimits::limits {

/// How keyframe voxels are cut and filled (docs/hierarchy.md).
struct KeyframeParams {
  /// Keyframe width h = parent coarse width / 2^depth; −1 picks the deepest depth ≤ max_depth at
  /// which the typical (sample-weighted median) paired frame's keyframe voxel holds at least
  /// min_samples frames.
  int depth = -1;
  int max_depth = 5;
  /// A keyframe voxel with fewer paired frames borrows its ancestor's limit.
  std::int64_t min_samples = 150;
  /// A keyframe learns from the frames whose parent point lies within gather·h (per axis) of its
  /// centre: 0.5 is its own voxel, larger values share frames with the neighbours (smoothing).
  double gather = 0.5;

  bool operator==(const KeyframeParams&) const = default;
};

/// The keyframe centres: node (i, j, k) sits at origin + (i, j, k)·width in parent coordinates;
/// unused axes (parents with fewer than 3 DOF) have dims 1.
struct KeyframeLattice {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double width = 1.0;
  Eigen::Vector3i dims = Eigen::Vector3i::Ones();
  [[nodiscard]] std::int64_t nodes() const {
    return static_cast<std::int64_t>(dims[0]) * dims[1] * dims[2];
  }
};

/// A keyframe: a child limit and where it was learned.
struct Keyframe {
  /// −1 for the root (every paired frame); d ≥ 0 for a keyframe voxel of width
  /// coarse width / 2^d.
  int depth = -1;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< voxel centre in parent coordinates (root: 0)
  double width = 0.0;                                ///< voxel width (root: 0)
  std::int64_t samples = 0;                       ///< paired frames it was learned from
  JointLimit limit;                               ///< the child's limit, named like the child
};

/// The conditioned child limit at one pair of poses.
struct CoupledEvaluation {
  /// Blended value, iso, validity and gradient with respect to the child's coordinates (the
  /// same meaning as JointLimit::evaluate's).
  JointEvaluation child;
  /// ∂value/∂(parent coordinates): the tangent gradient for a 3-DOF parent (right perturbation),
  /// the angle gradient otherwise; first parent dof() entries used.
  Eigen::Vector3d parent_gradient = Eigen::Vector3d::Zero();
  int keyframes = 0;  ///< distinct keyframe limits blended (1 … 2^parent dof)
  /// The child's own limit at the same pose, when one was passed to evaluate().
  std::optional<JointEvaluation> own;
  /// The parent's own limit at the parent pose, when one was passed to evaluate() (equal to
  /// parent_limit.evaluate(parent)).
  std::optional<JointEvaluation> parent;
};

/// What learning a coupling did.
struct CouplingReport {
  std::int64_t paired = 0;  ///< frames where parent and child were both known
  int depth = 0;
  double width = 0.0;
  std::int64_t keyframe_voxels = 0;  ///< finest-level voxels that saw any frame
  std::int64_t own = 0;              ///< of those, voxels with a limit of their own
  std::int64_t borrowed = 0;         ///< voxels that saw frames but borrow an ancestor's limit
  std::int64_t keyframes = 0;        ///< stored keyframe limits, all levels
};

class Coupling;

/// The conditioned child limit with the parent held at one pose (Coupling::at): the keyframe
/// limits blended there and their weights. value(child) equals Coupling::value(parent, child)
/// bit for bit, without redoing the parent's part (its coordinates, the lattice weights) at
/// every call: for searches that move only the child, such as the projection's seeds. It refers
/// to the coupling, which must outlive it.
class ConditionedLimit {
 public:
  /// @throws InvalidInputError if made otherwise than by Coupling::at, or the child pose has the
  ///         wrong DOF.
  [[nodiscard]] double value(const JointPose& child) const;
  [[nodiscard]] int keyframes() const { return count_; }  ///< distinct keyframe limits blended

 private:
  friend class Coupling;
  const Coupling* coupling_ = nullptr;
  std::array<const JointLimit*, 8> limits_{};
  std::array<double, 8> weights_{};
  int count_ = 0;
};

class Coupling {
 public:
  /// Learns the child's limit per keyframe voxel from paired frames.
  /// @param parent   the parent's (marginal) limit; gives the DOF and the voxel grid width
  /// @param child    the child's (marginal) limit; gives the name, DOF, kind and sequence
  /// @param parents, children  paired poses, equal lengths
  /// @throws InvalidInputError on mismatched lengths or DOF, no paired frame, or bad params.
  [[nodiscard]] static Coupling learn(const JointLimit& parent, const JointLimit& child,
                                      std::span<const JointPose> parents,
                                      std::span<const JointPose> children,
                                      const KeyframeParams& params, const field::VoxelParams& voxel,
                                      const field::FieldParams& field,
                                      CouplingReport* report = nullptr);

  /// Assembles a coupling from stored parts (model files).
  /// @throws InvalidInputError on an inconsistent lattice, a node index out of range, keyframes
  ///         of different kinds or DOF, or no root keyframe (keyframes[0] must have depth −1).
  [[nodiscard]] static Coupling from_parts(std::string parent, int parent_dof, KeyframeLattice lattice,
                                           std::vector<std::int32_t> nodes,
                                           std::vector<Keyframe> keyframes, KeyframeParams params);

  [[nodiscard]] const std::string& parent() const { return parent_; }
  [[nodiscard]] const std::string& child() const { return keyframes_.front().limit.name(); }
  [[nodiscard]] int parent_dof() const { return parent_dof_; }
  [[nodiscard]] int child_dof() const { return keyframes_.front().limit.dof(); }
  [[nodiscard]] const KeyframeLattice& lattice() const { return lattice_; }
  /// Per lattice node (x fastest), the index of its keyframe.
  [[nodiscard]] const std::vector<std::int32_t>& nodes() const { return nodes_; }
  /// keyframes()[0] is the root.
  [[nodiscard]] const std::vector<Keyframe>& keyframes() const { return keyframes_; }
  [[nodiscard]] const KeyframeParams& params() const { return params_; }
  /// The keyframe used at the lattice node nearest to a parent pose.
  [[nodiscard]] const Keyframe& keyframe_at(const JointPose& parent) const;

  /// With `own` (the child joint's own limit, as in the model), its evaluation at the same pose
  /// is returned too; with `parent_limit` (the parent joint's limit), the parent's evaluation.
  /// Their lookups are interleaved with the keyframes' so that their cache misses overlap: with
  /// both, this one call is a whole hierarchical check of the pair.
  /// @throws InvalidInputError if a pose has the wrong DOF or an invalid rotation, or `own`
  ///         (`parent_limit`) is not a limit of the child (parent) joint.
  [[nodiscard]] CoupledEvaluation evaluate(const JointPose& parent, const JointPose& child,
                                           const JointLimit* own = nullptr,
                                           const JointLimit* parent_limit = nullptr) const;
  /// The conditioned child's value only (no gradients); with `own`, its value goes to *own_value.
  [[nodiscard]] double value(const JointPose& parent, const JointPose& child, const JointLimit* own = nullptr,
                             double* own_value = nullptr) const;
  /// The child's conditioned limit with the parent held at `parent`.
  /// @throws InvalidInputError if the parent pose has the wrong DOF or is not finite.
  [[nodiscard]] ConditionedLimit at(const JointPose& parent) const;

 private:
  Coupling() = default;
  /// The distinct keyframes of the lattice corners around a parent point, their summed
  /// weights and (kGradient) the weights' gradients in parent coordinates.
  struct Corners {
    std::array<std::int32_t, 8> keyframe{};
    std::array<double, 8> weight{};
    std::array<Eigen::Vector3d, 8> weight_gradient;
    int count = 0;
  };
  template <bool kGradient>
  [[nodiscard]] Corners corners(const Eigen::Vector3d& x) const;
  template <bool kGradient>
  void blend(const JointPose& parent, const JointPose& child, const JointLimit* own, const JointLimit* parent_limit,
             CoupledEvaluation& out) const;
  void check_limits(const JointLimit* own, const JointLimit* parent_limit) const;
  std::string parent_;
  int parent_dof_ = 0;
  KeyframeLattice lattice_;
  std::vector<std::int32_t> nodes_;
  std::vector<Keyframe> keyframes_;
  KeyframeParams params_;
};

}  // namespace jointlimits::limits

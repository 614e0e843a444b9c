#pragma once
/// @file
/// Fitting the soft body's trunk to one frame of points at a known pose (docs/tracking.md,
/// "The trunk's shape"): the tracker starts from the true pose at its first frame, and the
/// default trunk ellipsoids are an average adult's, not the subject's. A trunk a few centimetres
/// off pulls the thorax, and the shoulders with it, towards a better fit of the trunk's points.
///
/// - **Trunk metaballs:** those attached to the root joint or to a joint joined to the root by
///   fixed joints only (kinematics::upper_body: the thorax's chest and abdomen, the pelvis and
///   the thighs' tops).
/// - **Trunk points:** the points the trunk explains at the pose, i.e. whose largest segment
///   field (SoftBody::distance's `segment`) is a trunk joint's. Chosen once, at the start.
/// - **Parameters:** per trunk metaball, its centre (3, metres, in its joint's frame, added) and
///   the logarithms of its semi-axes' scale factors (3). Orientations and every other metaball
///   are kept.
/// - **Cost:** Σ_i 2 ρ(r_i) over the trunk points, r_i = D(x_i) / max(|∇_x D(x_i)|, min_gradient)
///   with the normalisation of the start (the tracker's metric residuals), ρ the robust loss whose
///   IRLS weight is `robust` (Cauchy by default: ρ = c²/2 · log(1 + r²/c²), constant from the
///   cut-off on); plus reg² · m · Σ (shift² + (a · s)²), m the number of trunk
///   points, a semi-axis a with log-scale s counted as the surface's move a · s: a prior, in
///   metres of surface, that keeps metaballs the data does not see where they were.
/// - **Solver:** Levenberg–Marquardt on the normal equations weighted by the current robust
///   weights (IRLS), with a forward-difference Jacobian (step 10⁻⁵); a step is kept only if the
///   cost falls, so cost_after ≤ cost_before; at most `max_iterations` accepted steps.
///   Deterministic.
///
/// Thread-safety: a pure function of its arguments.

#include <vector>

#include <Eigen/Core>

#include "jointlimits/kinematics/body.hpp"
#include "jointlimits/tracking/soft_body.hpp"

namespace jointlimits::tracking {

struct TrunkFitParams {
  RobustWeighting robust = {RobustKernel::kCauchy, 0.03, 0.12};  ///< as TrackerParams::robust
  double min_gradient = 1.0;   ///< per metre: as TrackerParams::min_gradient
  double regularisation = 0.05;  ///< reg: per metre of surface moved (centre shift, a · log-scale)
  int max_iterations = 30;
};

struct TrunkFit {
  SoftBody body;                 ///< the input body with its trunk metaballs fitted
  std::vector<int> metaballs;    ///< indices (into body.metaballs()) of the fitted metaballs
  int points = 0;                ///< trunk points used
  int iterations = 0;            ///< accepted steps
  double cost_before = 0.0;      ///< the cost at the start
  double cost_after = 0.0;       ///< the cost at the result (≤ cost_before)
  /// Per fitted metaball: the centre shift (joint frame, metres) and the semi-axes' scale.
  std::vector<Eigen::Vector3d> shift, scale;
};

/// @throws InvalidInputError if `pose` does not fit the body, a parameter is out of range
///         (regularisation or min_gradient not positive and finite, max_iterations < 0), or the
///         body has no trunk metaball. With no trunk point (none in view), the body comes back
///         unchanged (points = 0).
[[nodiscard]] TrunkFit fit_trunk(const SoftBody& body, const kinematics::BodyPose& pose, const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                 const TrunkFitParams& params = {});

}  // namespace jointlimits::tracking

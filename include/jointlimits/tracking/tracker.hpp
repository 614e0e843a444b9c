#pragma once
/// @file
/// The per-frame fit of an articulated soft body to 3-D points (Herda et al. 2004, §5.1), with
/// the joint limits as higher-priority constraints: docs/tracking.md.
///
/// For one frame, from a start pose (the previous frame's result or a prediction: a warm start):
///   minimise Σ_i w_i r_i(Θ)²   subject to   the limits of the limited joints,
/// by task-priority steps (solver::step): the limits of the joints at the top of each limited
/// chain first (the shoulders), the limits of their children conditioned on them next (the
/// elbows), the data term last, in the null space of both. r_i is the soft body's algebraic
/// distance D(x_i, Θ) (tracking/soft_body.hpp), by default divided by |∇_x D| to make it a
/// distance in metres (metric_residuals); the weights w_i are iteratively re-weighted (IRLS)
/// from the residuals at the start of every iteration (RobustWeighting). A prior on the root
/// (root_prior) joins the data level.
///
/// Each iteration: residuals and Jacobian at the current pose, weights, one step, then a
/// backtracking line search on the weighted cost with the weights held (up to `halvings`
/// halvings). With limits enforced, a trial that leaves a limited joint more violated than
/// before is first corrected by steps of the limit levels alone (limit_corrections), and refused
/// if it is still more violated. The fit stops when a step or the relative cost decrease falls below
/// its tolerance, no trial is accepted, or after max_iterations.
///
/// Limits. Every body joint whose `limit` names a joint of the model is checked (also with
/// enforcement off: `FrameFit::valid` is then the tracker's report of impossible poses). Joints
/// are grouped into chains (a limited joint and the limited joints below it, e.g. shoulder →
/// elbow per arm); each chain is one solver::LimitTasks over the model, so a mirrored left arm
/// uses the right-arm model unchanged (kinematics::JointSpec::mirrored). With enforcement on, an
/// invalid start pose is projected onto the valid set first (project_start), and a
/// frame whose fit still ends invalid (the linearised constraints overshot) is projected onto
/// the valid set (solver::Projector), chain by chain, and `projected` says so; up to
/// `refit_iterations` further steps then pull it towards the data again, each kept only if the
/// pose stays valid.
///
/// Thread-safety: a Tracker is immutable; fit() may run concurrently.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/kinematics/body.hpp"
#include "jointlimits/limits/model.hpp"
#include "jointlimits/solver/task_priority.hpp"
#include "jointlimits/tracking/soft_body.hpp"

namespace jointlimits::tracking {

/// A stereo rig's depth noise, for the data term's weights (docs/tracking.md, "Depth noise and radial residuals"). A
/// stereo point is off mostly along its viewing ray: σ_Z = Z² σ_d / (f B) at depth Z (disparity
/// noise σ_d in pixels, focal length f in pixels, baseline B), against `surface_sigma` in every
/// direction (the lateral error and the body's mismatch with the skin). Its error along the
/// skin's normal n then has the variance σ_s² + σ_Z² (n·v)², v the ray's direction, and the
/// point's weight is multiplied by σ_s² / (σ_s² + σ_Z² (n·v)²): a point on skin that faces the
/// camera, whose depth noise moves it across the skin, counts less than one at a silhouette,
/// whose depth noise moves it along the skin.
struct DepthNoise {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< the reference camera's centre, world, metres
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();   ///< its optical axis, world (normalised on use)
  double focal_px = 525.0;
  double baseline_m = 0.12;
  double sigma_d_px = 0.2;
  double surface_sigma = 0.002;  ///< σ_s, metres (chosen on clips outside the benchmark's, docs/tracking.md)
};

struct TrackerParams {
  /// Solver settings of each step: damping (min_damping is the Levenberg–Marquardt floor of the
  /// data level), the inequality target of held limit rows (field units, F − iso) and the
  /// per-step cap max_step (|Δθ|₂, radians and metres mixed). max_iterations and the tolerances
  /// below are the tracker's own.
  solver::SolverParams solver = default_solver();
  int max_iterations = 8;
  double step_tolerance = 1e-4;  ///< stop when the accepted |Δθ|₂ is below this
  double cost_tolerance = 1e-3;  ///< stop when the weighted cost falls by less than this fraction
  int halvings = 4;              ///< line-search halvings per iteration
  /// With enforce_limits: a line-search trial that leaves a limit more violated than the pose it
  /// starts from is first corrected by up to this many steps of the limit levels alone (from the
  /// trial; the least change that brings their rows back to the inequality target, capped at
  /// solver.max_step), and refused only if it is still more violated. Without it, a step along a
  /// curved boundary is refused at every halving and the fit stalls there (docs/tracking.md).
  /// 0: no correction. 2 tracked no better than 1 on the stereo benchmark (docs/tracking.md).
  int limit_corrections = 1;
  /// IRLS weights of the residuals: Cauchy with a 3 cm scale, points 12 cm or more outside the
  /// skin dropped (metric residuals; measured on the stereo benchmark, docs/tracking.md).
  RobustWeighting robust = {RobustKernel::kCauchy, 0.03, 0.12};
  /// Residuals in metres: D_i / |∇_x D_i| (the first-order Euclidean distance to the skin,
  /// Taubin), the normalisation held fixed during an iteration; `robust` is then in metres.
  /// false: the algebraic D itself (dimensionless; set `robust` in units of D).
  bool metric_residuals = true;
  double min_gradient = 1.0;  ///< per metre: |∇_x D| floor of the normalisation
  /// With metric_residuals: the residual is ψ(D) / |∇_x ψ(D)| (SoftBody::radial), the exact
  /// distance to an isolated spherical metaball inside and out, instead of D / |∇_x D|, which
  /// overestimates it away from the skin (2.6 times at twice the radius). The Jacobian rows are
  /// ψ'(D) ∂D/∂θ / |∇_x ψ|, the same as D's where min_gradient does not bind: mostly only the
  /// residuals' values change. Off by default: on the stereo benchmark
  /// it tracked no better (docs/tracking.md, "Depth noise and radial residuals").
  bool radial_residuals = false;
  /// The stereo rig's depth noise (DepthNoise); none (the default): every point weighted alike.
  /// From the true pose it halves the fit's error on the stereo benchmark, but tracks are lost
  /// more often (docs/tracking.md, "Depth noise and radial residuals").
  std::optional<DepthNoise> depth_noise;
  /// A prior on the root (thorax) pulling it towards the start pose (the prediction), as rows
  /// of the data level: √m · root_prior · (θ_root ⊖ θ_start), m the number of points; per radian
  /// of rotation and per metre of translation, in the residuals' unit. The trunk's orientation is
  /// weakly determined by stereo points on a blob-like torso; without the prior it drifts and the
  /// arms' joint angles drift with it (docs/tracking.md; 0.2 measured there). 0: no prior.
  double root_prior = 0.2;
  bool enforce_limits = true;    ///< false: the unconstrained tracker (limits only reported)
  bool project_invalid = true;   ///< with enforce_limits: project a frame that ends invalid
  /// With enforce_limits: an invalid start pose (a prediction past a limit) is projected onto the
  /// valid set before the first step, chain by chain. The steps never accept a trial more
  /// violated than the pose (a valid pose stays exactly valid), so a frame whose every chain was
  /// projected ends valid without the data-blind projection of project_invalid; that one remains
  /// for a chain the projector could not make valid.
  bool project_start = true;
  /// After a projection, up to this many further steps from the projected pose, each kept only
  /// if the pose stays valid (the data pulls again inside the valid set). 0: the projection is
  /// the result.
  int refit_iterations = 4;
  solver::StepRule rule = solver::StepRule::kPriority;

  [[nodiscard]] static solver::SolverParams default_solver() {
    solver::SolverParams p;
    p.min_damping = 0.05;
    p.max_damping = 0.5;
    p.singular_region = 0.1;
    p.inequality_target = 0.1;
    p.max_step = 0.3;
    return p;
  }
};

/// One limited body joint as the tracker sees it.
struct LimitedJoint {
  int body_joint = -1;     ///< index in the body
  std::string limit;       ///< the model's joint
  int chain = -1;          ///< index of its chain
};

struct FrameFit {
  kinematics::BodyPose pose;
  int iterations = 0;       ///< accepted steps
  double cost = 0.0;        ///< Σ w_i r_i² at the result (r metric or algebraic, TrackerParams::metric_residuals)
  double mean_abs_distance = 0.0;  ///< mean |r_i| over the points with a non-zero weight (metres when metric)
  int inliers = 0;          ///< points with a non-zero weight at the result
  bool valid = true;        ///< every limited joint valid under the model at the result
  bool projected = false;   ///< the result was projected onto the valid set
  /// The start pose was invalid and the projection moved some chain of it (TrackerParams::project_start).
  bool start_projected = false;
  /// Per limited joint (LimitedJoint order), the smallest g = F − iso of its rows at the result.
  std::vector<double> margins;
};

class Tracker {
 public:
  /// @param model  may be null: no limits at all (every frame valid).
  /// @throws InvalidInputError if a limited joint's DOF differs from its model joint's, or a
  ///         parameter is out of range (max_iterations, refit_iterations, halvings or limit_corrections < 0, root_prior < 0,
  ///         non-finite values).
  Tracker(SoftBody body, std::shared_ptr<const limits::JointLimitModel> model, TrackerParams params = {});
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  [[nodiscard]] const SoftBody& soft_body() const;
  [[nodiscard]] const kinematics::Body& body() const { return soft_body().body(); }
  [[nodiscard]] const TrackerParams& params() const;
  /// The body joints checked against the model (those whose limit the model knows).
  [[nodiscard]] const std::vector<LimitedJoint>& limited_joints() const;

  /// Fits one frame. `points`: 3 × m, world, metres (non-finite columns are ignored: weight 0).
  /// @throws InvalidInputError if `start` does not fit the body (kinematics::check_pose).
  [[nodiscard]] FrameFit fit(const kinematics::BodyPose& start, const Eigen::Ref<const Eigen::Matrix3Xd>& points) const;

  /// Per limited joint, its margin (the smallest F − iso of its rows) at `pose`.
  [[nodiscard]] std::vector<double> margins(const kinematics::BodyPose& pose) const;
  /// Every limited joint valid at `pose`.
  [[nodiscard]] bool valid(const kinematics::BodyPose& pose) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace jointlimits::tracking

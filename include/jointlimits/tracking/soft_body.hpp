#pragma once
/// @file
/// The body shape of the tracker (Herda et al. 2004, §5; Plänkers and Fua, "Articulated soft
/// objects for multiview shape and motion capture", IEEE PAMI 25(10), 2003): ellipsoidal
/// metaballs attached to the joints of a kinematics::Body, the skin as a level set of the sum of
/// their exponential fields, the algebraic distance D(x, Θ) of a 3-D point to the skin, its
/// analytic Jacobian with respect to the body's tangent, and robust weights. docs/body.md.
///
/// - **Metaball field.** A metaball i attached to joint j has a centre c_i, an orientation R_i
///   and semi-axes a_i in the joint frame. For a world point x, with u = (R_WJ R_i)ᵀ (x − C_i)
///   and C_i its world centre, ρ² = Σ_k (u_k / a_ik)² is its ellipsoidal radius and its field is
///       f_i(x) = g(ρ²),   g(s) = (exp(−κ s) − e_c) / (1 − e_c) for s < ρ_c², 0 beyond,
///   with e_c = exp(−κ ρ_c²): Plänkers and Fua's exp(−2 d) of the quadratic distance d = κ ρ²/2,
///   cut at the support radius ρ_c (`SoftBodyParams::support`) and shifted so that it reaches 0
///   there continuously. κ is chosen (`SoftBody::kappa`) so that g(1) = L exactly: **the skin of
///   an isolated metaball is the ellipsoid of semi-axes a_i**. g(0) = 1, g is decreasing.
/// - **Skin and algebraic distance.** F(x, Θ) = Σ_i f_i(x); the skin is F = L
///   (`SoftBodyParams::level`). The algebraic distance is
///       D(x, Θ) = L − F(x, Θ)       (Attachment::kSum, the default),
///   dimensionless: 0 on the skin, > 0 outside, < 0 inside, D ≤ L everywhere and D = L where no
///   metaball reaches x. Near the skin of an isolated metaball D ≈ 2 κ e^{−κ} / (1 − e_c) · e / a
///   = 0.70 e / a (defaults) for an outward Euclidean offset e along a semi-axis a (so D = 0.1 is
///   about 6 mm outside an upper arm of a = 45 mm, 21 mm outside a chest of a = 150 mm). With Attachment::kNearestSegment, D = L − max_j F_j with F_j
///   the field of the metaballs of joint j alone: each point is explained by one segment (the
///   one whose field at it is largest), so data on the hip does not push the arm away where their
///   fields overlap; D is continuous, with a kink where the largest segment changes.
///   The fields decay exponentially: a point far from every metaball has D = L and a zero
///   Jacobian, so gross outliers cannot pull the body (the robustness Herda et al. mention).
/// - **Jacobian.** A metaball moving with joint j sees a fixed world point move the opposite
///   way: ∂D/∂θ_k = Σ_i ∇f_i(x) · (ω_k × x + v_k) over the metaballs i whose joint is moved by
///   column k (kinematics::BodyData's motion columns), ∇f_i the world gradient of f_i.
/// - **Cost.** Per point, only segments whose bounding sphere (of their metaballs' supports)
///   contains x, and only metaballs with ρ < ρ_c, are evaluated; the Jacobian row is built by
///   summing the field gradients up the tree, O(joints + dof) per point; nothing is allocated per
///   point.
///
/// Thread-safety: a SoftBody is immutable; const methods may run concurrently, each with its own
/// SoftBodyData (or sharing one read-only).

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "jointlimits/kinematics/body.hpp"

namespace jointlimits::tracking {

/// One ellipsoidal metaball, fixed in the frame of `joint`.
struct Metaball {
  int joint = 0;                                  ///< index into the body's joints
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< in the joint frame, metres
  /// Semi-axes (metres, > 0) along the columns of `orientation`: the skin of this metaball alone.
  Eigen::Vector3d semi_axes = Eigen::Vector3d::Constant(0.05);
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< ellipsoid axes in the joint frame
};

enum class Attachment {
  kSum,             ///< D = L − Σ_i f_i: the level set of the sum of every metaball's field
  kNearestSegment,  ///< D = L − max_j F_j: each point explained by the one segment nearest it
};

struct SoftBodyParams {
  double level = 0.5;    ///< L ∈ (0, 1): the skin is F = L
  double support = 2.5;  ///< ρ_c: each field is cut at this ellipsoidal radius; (1 − L) ρ_c² > 1
  Attachment attachment = Attachment::kSum;
};

/// The distance of one point and what it was computed from.
struct PointDistance {
  double distance = 0.0;  ///< D(x, Θ)
  double field = 0.0;     ///< the field D came from: F (kSum) or the nearest segment's F_j
  int segment = -1;       ///< the joint whose metaballs' field at x is largest; −1 if none reaches x
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  ///< ∂D/∂x, world, per metre
};

/// Per-pose data of a SoftBody: its metaballs placed in the world and the body's motion columns.
/// Reused across poses: after the first prepare() for a body, nothing is allocated.
struct SoftBodyData {
  std::vector<Eigen::Vector3d> centre;    ///< per metaball, world C_i
  std::vector<Eigen::Matrix3d> to_unit;   ///< per metaball: u / a = to_unit · (x − C_i)
  std::vector<Eigen::Vector3d> segment_centre;  ///< per segment, world centre of its bounding sphere
  /// 6 × n: per tangent column, kinematics::BodyData's linear v_k (rows 0–2) over angular ω_k (3–5).
  Eigen::Matrix<double, 6, Eigen::Dynamic> twist;
};

using RowMajorMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class SoftBody {
 public:
  /// Metaballs are stored grouped by joint in tree order (stable within a joint).
  /// @throws InvalidInputError if `metaballs` is empty, a joint index is out of range, a centre,
  ///         semi-axis or orientation is non-finite, a semi-axis is ≤ 0, an orientation has a
  ///         norm below 1e-12, level ∉ (0, 1), support is non-finite or (1 − L) ρ_c² ≤ 1.
  SoftBody(kinematics::Body body, std::vector<Metaball> metaballs, SoftBodyParams params = {});

  [[nodiscard]] const kinematics::Body& body() const { return body_; }
  [[nodiscard]] const std::vector<Metaball>& metaballs() const { return metaballs_; }
  [[nodiscard]] const SoftBodyParams& params() const { return params_; }
  /// κ of the field, solved so that kernel(1) == level (0.679 for the defaults; ln(1/L) without the cut).
  [[nodiscard]] double kappa() const { return kappa_; }
  /// g(ρ²): 1 at 0, L at 1, 0 from ρ_c² on; continuous and decreasing.
  [[nodiscard]] double kernel(double rho2) const;
  /// The radial distance ψ(D) = ρ − 1, ρ the ellipsoidal radius at which one metaball's field
  /// equals F = L − D (g(ρ²) = F, inverted): for a point reached by a single metaball, ψ is
  /// exactly its ellipsoidal radius minus 1, so ψ / |∇_x ψ| is the exact Euclidean distance to
  /// a spherical metaball's skin, inside and out, where D / |∇_x D| overestimates it far from
  /// the skin (docs/tracking.md, "Depth noise and radial residuals"). ψ(0) = 0 and ψ'(D) > 0 everywhere, so
  /// ψ / |∇_x ψ| and D / |∇_x D| agree to first order at the skin. Where F exceeds 1 (overlapping metaballs) or ρ² < ¼, ρ continues
  /// as ¼ + ρ² (C¹ at ρ² = ¼). Beyond the support (F = 0) ψ = ρ_c − 1, and `slope` is that of
  /// the last finite point (a point there has no gradient anyway).
  /// @param slope  if not null, receives dψ/dD.
  [[nodiscard]] double radial(double d, double* slope = nullptr) const;

  /// Places the metaballs at the pose that `kin` was computed for (kinematics::forward_kinematics
  /// of this body). @throws InvalidInputError if `kin` does not fit the body.
  void prepare(const kinematics::BodyData& kin, SoftBodyData& out) const;

  /// D, the field and ∂D/∂x at one world point. A non-finite x is reached by no metaball.
  /// For single queries (it allocates a small scratch); many points: residuals() / evaluate().
  [[nodiscard]] PointDistance distance(const SoftBodyData& data, const Eigen::Vector3d& x) const;

  /// r_i = D(x_i, Θ) for the columns x_i of `points` (3 × m, world, metres).
  /// @throws InvalidInputError if r.size() != m or data was not prepared for this body.
  void residuals(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r) const;

  /// Per point, the field of the segments (a segment: the metaballs of one joint) whose joint
  /// has `joints[j]` set: their largest F_j in `largest` and their sum in `sum` (each sized m).
  /// The field at x is max(largest over a partition of the joints) under kNearestSegment and the
  /// sum of the sums under kSum (up to rounding), so a caller that moves only some joints can
  /// keep the others' part (tracking::search_limbs).
  /// @throws InvalidInputError if joints.size() is not the body's joint count, an output's size
  ///         is not m, or data does not fit.
  void segment_fields(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, const std::vector<char>& joints,
                      Eigen::Ref<Eigen::VectorXd> largest, Eigen::Ref<Eigen::VectorXd> sum) const;

  /// r as residuals(), and J_D_theta (m × n): row i = ∂D(x_i, Θ)/∂θ in the body's tangent layout.
  /// Column-major storage (solver::Task::jacobian) or row-major; every entry is written.
  /// @throws InvalidInputError if r.size() != m, J is not m × body().dof(), or data does not fit.
  /// With `gradient_norms`, also |∂D(x_i)/∂x| per point (resized to m), for metric residuals;
  /// with `gradients`, ∂D(x_i)/∂x itself (world, per metre; resized to 3 × m; 0 where no
  /// metaball reaches x_i).
  void evaluate(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r,
                Eigen::Ref<Eigen::MatrixXd> J, Eigen::VectorXd* gradient_norms = nullptr, Eigen::Matrix3Xd* gradients = nullptr) const;
  void evaluate(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r,
                Eigen::Ref<RowMajorMatrixXd> J) const;

 private:
  struct Segment {
    int joint = 0;
    int begin = 0, end = 0;  // metaball range
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // bounding sphere, joint frame
    double radius2 = 0.0;    // squared radius
  };
  struct Scratch;

  void check_data(const SoftBodyData& data) const;
  // As distance(), with `segment` an index into segments_; leaves each segment's field and
  // (if `gradients`; else the gradients stay zero) its gradient at x in `s`.
  PointDistance point(const SoftBodyData& data, const Eigen::Vector3d& x, Scratch& s, bool gradients) const;
  template <class Matrix>
  void write_row(const SoftBodyData& data, const Eigen::Vector3d& x, int last, Scratch& s, Matrix& J, Eigen::Index row) const;
  template <class Matrix>
  void evaluate_impl(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r, Matrix& J,
                     Eigen::VectorXd* gradient_norms, Eigen::Matrix3Xd* gradients) const;

  kinematics::Body body_;
  std::vector<Metaball> metaballs_;
  std::vector<double> reach2_;  // per metaball: squared radius of the sphere around its support
  std::vector<Segment> segments_;
  std::vector<int> parent_, first_column_, columns_;  // the body's tree and tangent layout, per joint
  SoftBodyParams params_;
  double kappa_ = 0.0;
  double cut_value_ = 0.0;  // e_c
  double inv_norm_ = 1.0;   // 1 / (1 − e_c)
};

/// Radii of the default soft body (metres; semi-axes as (x, y, z) of the joint's frame).
/// Defaults: an adult of 1.75 m (docs/body.md).
struct UpperBodyShape {
  Eigen::Vector3d upper_chest{0.09, 0.10, 0.15};  ///< thorax, centred (−0.08, −0.08, 0) in T
  Eigen::Vector3d lower_chest{0.11, 0.12, 0.14};  ///< thorax, centred (−0.08, −0.24, 0)
  Eigen::Vector3d abdomen{0.10, 0.10, 0.13};      ///< thorax, centred 0.40 m below the notch
  Eigen::Vector3d pelvis{0.10, 0.09, 0.16};       ///< pelvis, centred just above the mid-hip point
  double thigh_radius = 0.08;                     ///< top of each thigh, 0.14 m below its hip centre
  double neck_radius = 0.055;
  Eigen::Vector3d head{0.10, 0.12, 0.08};
  double upper_arm_radius = 0.045;  ///< two ellipsoids per upper arm
  double elbow_radius = 0.040;      ///< forearm, elbow half
  double wrist_radius = 0.030;      ///< forearm, wrist half
  double hand_half_width = 0.045;   ///< across the palm (x of the wrist frame: thumb side)
  double hand_half_thickness = 0.018;
};

/// The default soft body on kinematics::upper_body(dims): 18 metaballs on the trunk (upper and
/// lower chest, abdomen), pelvis and the tops of the thighs, neck, head, upper arms and forearms
/// (two ellipsoids each, semi-axis 0.3 × the segment length along the bone, at ¼ and ¾ of it) and
/// hands; the left side is the mirror image (S c, S R S) of the right.
/// @throws InvalidInputError as kinematics::upper_body, or if a radius is not positive and finite.
[[nodiscard]] SoftBody upper_body_soft_body(const kinematics::UpperBodyDimensions& dims = {}, const UpperBodyShape& shape = {},
                                            SoftBodyParams params = {});

/// `count` points on the skin of `body` at `pose` (for tests and benchmarks): along uniformly
/// random rays from uniformly chosen metaball centres that lie inside the skin, the crossing
/// D = 0 within 0.5 m, by bisection (to 1e-12 m). Seeded: the same arguments give the same points.
/// @throws InvalidInputError if count < 0, or as kinematics::forward_kinematics.
[[nodiscard]] Eigen::Matrix3Xd skin_points(const SoftBody& body, const kinematics::BodyPose& pose, int count, std::uint64_t seed);

/// Robust weighting of the residuals for iteratively reweighted least squares.
enum class RobustKernel {
  kLeastSquares,  ///< w = 1
  kHuber,         ///< w = min(1, c / |r|)
  kCauchy,        ///< w = 1 / (1 + (r / c)²)
  kGemanMcClure,  ///< w = 1 / (1 + (r / c)²)²
};

struct RobustWeighting {
  RobustKernel kernel = RobustKernel::kCauchy;
  double scale = 0.2;  ///< c, in units of D (≈ 13 mm outside an upper arm of 45 mm, see D above)
  /// Hard cut-off: w = 0 when r ≥ cutoff, i.e. for points where F ≤ L − cutoff (far from every
  /// metaball; with L = ½ the default drops F ≤ 0.025, beyond about 2.2 semi-axes of an isolated
  /// metaball). Points inside (r < 0) are never cut.
  double cutoff = 0.475;
};

/// The IRLS weight of one residual: non-increasing in |r|, 1 at r = 0, 0 from r ≥ cutoff on.
/// @throws InvalidInputError if scale ≤ 0 or a parameter is non-finite. A non-finite r gets 0.
[[nodiscard]] double robust_weight(double residual, const RobustWeighting& w);

/// weights_i = robust_weight(residuals_i). @throws InvalidInputError on a size mismatch or as
/// robust_weight.
void robust_weights(const Eigen::Ref<const Eigen::VectorXd>& residuals, const RobustWeighting& w, Eigen::Ref<Eigen::VectorXd> weights);

}  // namespace jointlimits::tracking

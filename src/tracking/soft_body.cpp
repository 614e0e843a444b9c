#include "jointlimits/tracking/soft_body.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "jointlimits/core/error.hpp"
#include "jointlimits/core/random.hpp"

namespace jointlimits::tracking {
namespace {

using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

// κ with g(1) = L: h(κ) = e^{−κ} − L − (1 − L) e^{−κ s_c} = 0. h > 0 just above 0 when
// (1 − L) s_c > 1 and h(ln 1/L) < 0, so bisection on (0, ln 1/L] finds the root.
double solve_kappa(double level, double support2) {
  auto h = [&](double k) { return std::exp(-k) - level - (1.0 - level) * std::exp(-k * support2); };
  double hi = std::log(1.0 / level);
  double lo = hi;
  for (int i = 0; h(lo) <= 0.0; ++i) {
    if (i == 200) throw InvalidInputError("tracking::SoftBody: no field rate for level " + std::to_string(level) + " and this support (too close to the minimum)");
    lo *= 0.5;
  }
  for (int i = 0; i < 200 && hi - lo > 1e-16 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (h(mid) > 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

void check_params(const SoftBodyParams& p) {
  if (!(p.level > 0.0 && p.level < 1.0)) throw InvalidInputError("tracking::SoftBody: level must be in (0, 1), got " + std::to_string(p.level));
  if (!std::isfinite(p.support) || !((1.0 - p.level) * p.support * p.support > 1.0))
    throw InvalidInputError("tracking::SoftBody: support " + std::to_string(p.support) + " is too small for level " + std::to_string(p.level) +
                            " (need (1 - level) support^2 > 1)");
}

void check_metaball(Metaball& m, int joints, std::size_t i) {
  const std::string who = "tracking::SoftBody: metaball " + std::to_string(i);
  if (m.joint < 0 || m.joint >= joints) throw InvalidInputError(who + ": joint index " + std::to_string(m.joint) + " out of range 0.." + std::to_string(joints - 1));
  if (!m.centre.allFinite() || !m.semi_axes.allFinite() || !m.orientation.coeffs().allFinite()) throw InvalidInputError(who + ": non-finite parameter");
  if (m.semi_axes.minCoeff() <= 0.0) throw InvalidInputError(who + ": semi-axes must be positive");
  if (m.orientation.norm() < 1e-12) throw InvalidInputError(who + ": zero orientation quaternion");
  m.orientation.normalize();
}

}  // namespace

// Per-call scratch: per segment the field and its world gradient at the current point; per joint
// the gradients being summed up the tree for the Jacobian row.
struct SoftBody::Scratch {
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  std::vector<double> field;
  std::vector<Vector3d> gradient;
  std::vector<Vector3d> joint_gradient;
  std::vector<char> active;
  explicit Scratch(const SoftBody& b)
      : field(b.segments_.size()), gradient(b.segments_.size()), joint_gradient(static_cast<std::size_t>(b.body_.size()), Vector3d::Zero()),
        active(static_cast<std::size_t>(b.body_.size()), 0) {}
};

// Writes Jacobian row `row` from the field gradients in s.joint_gradient of the joints marked
// active (the highest index `last`): summed up the tree, joint j's columns are
// ∇F_subtree · (ω_k × x + v_k) = [∇F; x × ∇F] · [v_k; ω_k]. Leaves the scratch cleared.
template <class Matrix>
void SoftBody::write_row(const SoftBodyData& data, const Vector3d& x, int last, Scratch& s, Matrix& J, Eigen::Index row) const {
  for (Eigen::Index c = 0; c < J.cols(); ++c) J(row, c) = 0.0;
  for (int j = last; j >= 0; --j) {
    const auto uj = static_cast<std::size_t>(j);
    if (!s.active[uj]) continue;
    Vector3d& g = s.joint_gradient[uj];
    Scratch::Vector6d gm;
    gm << g, x.cross(g);
    for (int k = first_column_[uj]; k < first_column_[uj] + columns_[uj]; ++k) J(row, k) = gm.dot(data.twist.col(k));
    const int p = parent_[uj];
    if (p >= 0) {
      s.joint_gradient[static_cast<std::size_t>(p)] += g;
      s.active[static_cast<std::size_t>(p)] = 1;
    }
    g.setZero();
    s.active[uj] = 0;
  }
}

SoftBody::SoftBody(kinematics::Body body, std::vector<Metaball> metaballs, SoftBodyParams params)
    : body_(std::move(body)), metaballs_(std::move(metaballs)), params_(params) {
  if (metaballs_.empty()) throw InvalidInputError("tracking::SoftBody: no metaballs");
  check_params(params_);
  for (std::size_t i = 0; i < metaballs_.size(); ++i) check_metaball(metaballs_[i], body_.size(), i);
  std::stable_sort(metaballs_.begin(), metaballs_.end(), [](const Metaball& a, const Metaball& b) { return a.joint < b.joint; });
  const double s2 = params_.support * params_.support;
  kappa_ = solve_kappa(params_.level, s2);
  cut_value_ = std::exp(-kappa_ * s2);
  inv_norm_ = 1.0 / (1.0 - cut_value_);
  for (int j = 0; j < body_.size(); ++j) {
    parent_.push_back(body_.parent(j));
    first_column_.push_back(body_.tangent_offset(j));
    columns_.push_back(body_.joint_dof(j));
  }
  for (const Metaball& m : metaballs_) reach2_.push_back(s2 * m.semi_axes.maxCoeff() * m.semi_axes.maxCoeff() * (1.0 + 1e-12));
  for (int i = 0; i < static_cast<int>(metaballs_.size()); ++i) {
    if (segments_.empty() || segments_.back().joint != metaballs_[static_cast<std::size_t>(i)].joint)
      segments_.push_back({metaballs_[static_cast<std::size_t>(i)].joint, i, i, Vector3d::Zero(), 0.0});
    segments_.back().end = i + 1;
  }
  for (Segment& s : segments_) {  // bounding sphere of the supports: box centre, farthest reach
    Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
    for (int i = s.begin; i < s.end; ++i) {
      const Metaball& m = metaballs_[static_cast<std::size_t>(i)];
      const double reach = params_.support * m.semi_axes.maxCoeff();
      lo = lo.cwiseMin(m.centre - Vector3d::Constant(reach));
      hi = hi.cwiseMax(m.centre + Vector3d::Constant(reach));
    }
    s.centre = 0.5 * (lo + hi);
    double r = 0.0;
    for (int i = s.begin; i < s.end; ++i) {
      const Metaball& m = metaballs_[static_cast<std::size_t>(i)];
      r = std::max(r, (m.centre - s.centre).norm() + params_.support * m.semi_axes.maxCoeff());
    }
    s.radius2 = r * r * (1.0 + 1e-12);
  }
}

double SoftBody::kernel(double rho2) const {
  const double s2 = params_.support * params_.support;
  if (!(rho2 < s2)) return 0.0;
  return (std::exp(-kappa_ * rho2) - cut_value_) * inv_norm_;
}

double SoftBody::radial(double d, double* slope) const {
  // g(ρ²) = F  ⇔  ρ² = −ln(u) / κ with u = F (1 − e_c) + e_c, so dρ²/dD = (1 − e_c) / (κ u).
  const double support2 = params_.support * params_.support;
  const double f = std::max(params_.level - d, 0.0);
  const double u = f * (1.0 - cut_value_) + cut_value_;
  const double rho2 = std::min(-std::log(u) / kappa_, support2);
  const double drho2 = (1.0 - cut_value_) / (kappa_ * u);
  constexpr double kInner = 0.25;  // below it, ρ = ¼ + ρ² (value and slope of √ρ² at ¼)
  const bool inner = rho2 < kInner;
  const double rho = inner ? 0.25 + rho2 : std::sqrt(rho2);
  if (slope != nullptr) *slope = inner ? drho2 : drho2 / (2.0 * rho);
  return rho - 1.0;
}

void SoftBody::prepare(const kinematics::BodyData& kin, SoftBodyData& out) const {
  if (static_cast<int>(kin.frames.size()) != body_.size() || kin.angular.cols() != body_.dof() || kin.linear.cols() != body_.dof())
    throw InvalidInputError("tracking::SoftBody::prepare: the kinematics data was not computed for this body");
  out.centre.resize(metaballs_.size());
  out.to_unit.resize(metaballs_.size());
  out.segment_centre.resize(segments_.size());
  for (std::size_t i = 0; i < metaballs_.size(); ++i) {
    const Metaball& m = metaballs_[i];
    const kinematics::Frame& f = kin.frames[static_cast<std::size_t>(m.joint)];
    out.centre[i] = f.origin + f.rotation * m.centre;
    out.to_unit[i] = m.semi_axes.cwiseInverse().asDiagonal() * (f.rotation * m.orientation.toRotationMatrix()).transpose();
  }
  for (std::size_t s = 0; s < segments_.size(); ++s) out.segment_centre[s] = kin.point(segments_[s].joint, segments_[s].centre);
  out.twist.resize(6, body_.dof());
  out.twist.topRows<3>() = kin.linear;
  out.twist.bottomRows<3>() = kin.angular;
}

void SoftBody::check_data(const SoftBodyData& data) const {
  if (data.centre.size() != metaballs_.size() || data.to_unit.size() != metaballs_.size() || data.segment_centre.size() != segments_.size() ||
      data.twist.cols() != body_.dof())
    throw InvalidInputError("tracking::SoftBody: the data was not prepared for this soft body");
}

PointDistance SoftBody::point(const SoftBodyData& data, const Vector3d& x, Scratch& s, bool gradients) const {
  const double s2 = params_.support * params_.support;
  PointDistance out;
  double best = 0.0, total = 0.0;
  Vector3d total_gradient = Vector3d::Zero();
  for (std::size_t k = 0; k < segments_.size(); ++k) {
    s.field[k] = 0.0;
    s.gradient[k].setZero();
    if (!((x - data.segment_centre[k]).squaredNorm() < segments_[k].radius2)) continue;
    for (int i = segments_[k].begin; i < segments_[k].end; ++i) {
      const Vector3d dx = x - data.centre[static_cast<std::size_t>(i)];
      if (!(dx.squaredNorm() < reach2_[static_cast<std::size_t>(i)])) continue;
      const Matrix3d& M = data.to_unit[static_cast<std::size_t>(i)];
      const Vector3d q = M * dx;
      const double rho2 = q.squaredNorm();
      if (!(rho2 < s2)) continue;
      const double e = std::exp(-kappa_ * rho2);
      s.field[k] += (e - cut_value_) * inv_norm_;
      if (gradients) s.gradient[k] += (-2.0 * kappa_ * e * inv_norm_) * (M.transpose() * q);
    }
    total += s.field[k];
    total_gradient += s.gradient[k];
    if (s.field[k] > best) {
      best = s.field[k];
      out.segment = static_cast<int>(k);
    }
  }
  const bool nearest = params_.attachment == Attachment::kNearestSegment;
  out.field = nearest ? best : total;
  out.distance = params_.level - out.field;
  if (out.segment >= 0) out.gradient = nearest ? Vector3d(-s.gradient[static_cast<std::size_t>(out.segment)]) : Vector3d(-total_gradient);
  return out;
}

PointDistance SoftBody::distance(const SoftBodyData& data, const Vector3d& x) const {
  check_data(data);
  Scratch s(*this);
  PointDistance d = point(data, x, s, true);
  if (d.segment >= 0) d.segment = segments_[static_cast<std::size_t>(d.segment)].joint;
  return d;
}

void SoftBody::residuals(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r) const {
  check_data(data);
  if (r.size() != points.cols())
    throw InvalidInputError("tracking::SoftBody::residuals: " + std::to_string(points.cols()) + " points but " + std::to_string(r.size()) + " residuals");
  Scratch s(*this);
  for (Eigen::Index i = 0; i < points.cols(); ++i) r[i] = point(data, points.col(i), s, false).distance;
}

void SoftBody::segment_fields(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, const std::vector<char>& joints,
                              Eigen::Ref<Eigen::VectorXd> largest, Eigen::Ref<Eigen::VectorXd> sum) const {
  check_data(data);
  if (static_cast<int>(joints.size()) != body_.size() || largest.size() != points.cols() || sum.size() != points.cols())
    throw InvalidInputError("tracking::SoftBody::segment_fields: " + std::to_string(points.cols()) + " points and " + std::to_string(body_.size()) +
                            " joints, got " + std::to_string(largest.size()) + " and " + std::to_string(sum.size()) + " outputs and " +
                            std::to_string(joints.size()) + " joint flags");
  const double s2 = params_.support * params_.support;
  std::vector<std::size_t> chosen;
  for (std::size_t k = 0; k < segments_.size(); ++k) {
    if (joints[static_cast<std::size_t>(segments_[k].joint)] != 0) chosen.push_back(k);
  }
  for (Eigen::Index p = 0; p < points.cols(); ++p) {
    const Vector3d x = points.col(p);
    double best = 0.0, total = 0.0;
    for (const std::size_t k : chosen) {
      if (!((x - data.segment_centre[k]).squaredNorm() < segments_[k].radius2)) continue;
      double field = 0.0;
      for (int i = segments_[k].begin; i < segments_[k].end; ++i) {
        const Vector3d dx = x - data.centre[static_cast<std::size_t>(i)];
        if (!(dx.squaredNorm() < reach2_[static_cast<std::size_t>(i)])) continue;
        const double rho2 = (data.to_unit[static_cast<std::size_t>(i)] * dx).squaredNorm();
        if (rho2 < s2) field += (std::exp(-kappa_ * rho2) - cut_value_) * inv_norm_;
      }
      total += field;
      best = std::max(best, field);
    }
    largest[p] = best;
    sum[p] = total;
  }
}

template <class Matrix>
void SoftBody::evaluate_impl(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r, Matrix& J,
                             Eigen::VectorXd* gradient_norms, Eigen::Matrix3Xd* gradients) const {
  check_data(data);
  if (r.size() != points.cols() || J.rows() != points.cols() || J.cols() != body_.dof())
    throw InvalidInputError("tracking::SoftBody::evaluate: " + std::to_string(points.cols()) + " points need " + std::to_string(points.cols()) +
                            " residuals and a " + std::to_string(points.cols()) + " x " + std::to_string(body_.dof()) + " Jacobian, got " +
                            std::to_string(r.size()) + " and " + std::to_string(J.rows()) + " x " + std::to_string(J.cols()));
  Scratch s(*this);
  const bool nearest = params_.attachment == Attachment::kNearestSegment;
  if (gradient_norms != nullptr) gradient_norms->resize(points.cols());
  if (gradients != nullptr) gradients->resize(3, points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Vector3d x = points.col(i);
    const PointDistance d = point(data, x, s, true);
    r[i] = d.distance;
    if (gradient_norms != nullptr) (*gradient_norms)[i] = d.gradient.norm();
    if (gradients != nullptr) gradients->col(i) = d.gradient;
    int last = -1;
    for (std::size_t k = 0; k < segments_.size(); ++k) {
      if (s.field[k] == 0.0 || (nearest && static_cast<int>(k) != d.segment)) continue;
      const int j = segments_[k].joint;
      s.joint_gradient[static_cast<std::size_t>(j)] += s.gradient[k];
      s.active[static_cast<std::size_t>(j)] = 1;
      last = std::max(last, j);
    }
    write_row(data, x, last, s, J, i);
  }
}

void SoftBody::evaluate(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r,
                        Eigen::Ref<Eigen::MatrixXd> J, Eigen::VectorXd* gradient_norms, Eigen::Matrix3Xd* gradients) const {
  evaluate_impl(data, points, r, J, gradient_norms, gradients);
}

void SoftBody::evaluate(const SoftBodyData& data, const Eigen::Ref<const Eigen::Matrix3Xd>& points, Eigen::Ref<Eigen::VectorXd> r,
                        Eigen::Ref<RowMajorMatrixXd> J) const {
  evaluate_impl(data, points, r, J, nullptr, nullptr);
}

SoftBody upper_body_soft_body(const kinematics::UpperBodyDimensions& d, const UpperBodyShape& shape, SoftBodyParams params) {
  kinematics::Body body = kinematics::upper_body(d);
  for (const Vector3d& v : {shape.upper_chest, shape.lower_chest, shape.abdomen, shape.pelvis, shape.head})
    if (!v.allFinite() || v.minCoeff() <= 0.0) throw InvalidInputError("tracking::upper_body_soft_body: semi-axes must be positive and finite");
  for (double v : {shape.thigh_radius, shape.neck_radius, shape.upper_arm_radius, shape.elbow_radius, shape.wrist_radius, shape.hand_half_width,
                   shape.hand_half_thickness})
    if (!std::isfinite(v) || v <= 0.0) throw InvalidInputError("tracking::upper_body_soft_body: radii must be positive and finite");
  std::vector<Metaball> m;
  auto add = [&](const std::string& joint, Vector3d centre, Vector3d semi_axes) { m.push_back({body.index(joint), centre, semi_axes, Quaterniond::Identity()}); };
  add("thorax", {-0.08, -0.08, 0.0}, shape.upper_chest);
  add("thorax", {-0.08, -0.24, 0.0}, shape.lower_chest);
  add("thorax", {-0.07, -0.40, 0.0}, shape.abdomen);
  add("pelvis", {-0.02, 0.03, 0.0}, shape.pelvis);
  for (const double z : {1.0, -1.0}) add("pelvis", {0.0, -0.14, z * d.hip_width}, {shape.thigh_radius, 0.14, shape.thigh_radius});
  add("neck", {0.01, 0.05, 0.0}, Vector3d::Constant(shape.neck_radius));
  add("head", Vector3d::Zero(), shape.head);
  const Matrix3d S = Vector3d(1.0, 1.0, -1.0).asDiagonal();
  for (const bool left : {false, true}) {
    const std::string side = left ? "left_" : "right_";
    const std::size_t first = m.size();
    for (const double t : {0.25, 0.75}) add(side + "shoulder", {0.0, -t * d.upper_arm, 0.0}, {shape.upper_arm_radius, 0.3 * d.upper_arm, shape.upper_arm_radius});
    add(side + "elbow", {0.0, -0.25 * d.forearm, 0.0}, {shape.elbow_radius, 0.3 * d.forearm, shape.elbow_radius});
    add(side + "elbow", {0.0, -0.75 * d.forearm, 0.0}, {shape.wrist_radius, 0.3 * d.forearm, shape.wrist_radius});
    add(side + "wrist", {0.0, -0.45 * d.hand, 0.0}, {shape.hand_half_width, 0.45 * d.hand, shape.hand_half_thickness});
    if (!left) continue;
    for (std::size_t i = first; i < m.size(); ++i) {  // mirror image: S c, S R S
      m[i].centre = S * m[i].centre;
      m[i].orientation = Quaterniond(Matrix3d(S * m[i].orientation.toRotationMatrix() * S));
    }
  }
  return SoftBody(std::move(body), std::move(m), params);
}

Eigen::Matrix3Xd skin_points(const SoftBody& body, const kinematics::BodyPose& pose, int count, std::uint64_t seed) {
  if (count < 0) throw InvalidInputError("tracking::skin_points: negative count");
  kinematics::BodyData kin;
  SoftBodyData data;
  kinematics::forward_kinematics(body.body(), pose, kin);
  body.prepare(kin, data);
  std::mt19937_64 rng(seed);
  Eigen::Matrix3Xd out(3, count);
  const auto balls = static_cast<std::uint64_t>(body.metaballs().size());
  int made = 0;
  for (std::int64_t attempt = 0; made < count; ++attempt) {
    if (attempt > 1000 * static_cast<std::int64_t>(count) + 1000) throw InvalidInputError("tracking::skin_points: no skin found");
    const Vector3d c = data.centre[static_cast<std::size_t>(rng() % balls)];
    const Vector3d u = random::uniform_unit_vector(rng);
    double lo = 0.0, hi = 0.5;
    if (body.distance(data, c).distance >= 0.0 || body.distance(data, c + hi * u).distance <= 0.0) continue;
    while (hi - lo > 1e-12) {
      const double mid = 0.5 * (lo + hi);
      (body.distance(data, c + mid * u).distance < 0.0 ? lo : hi) = mid;
    }
    out.col(made++) = c + 0.5 * (lo + hi) * u;
  }
  return out;
}

double robust_weight(double residual, const RobustWeighting& w) {
  if (!std::isfinite(w.scale) || !(w.scale > 0.0) || std::isnan(w.cutoff))
    throw InvalidInputError("tracking::robust_weight: the scale must be positive and finite and the cut-off a number");
  if (!std::isfinite(residual) || residual >= w.cutoff) return 0.0;
  const double t = residual / w.scale;
  switch (w.kernel) {
    case RobustKernel::kLeastSquares: return 1.0;
    case RobustKernel::kHuber: return std::abs(t) <= 1.0 ? 1.0 : 1.0 / std::abs(t);
    case RobustKernel::kCauchy: return 1.0 / (1.0 + t * t);
    case RobustKernel::kGemanMcClure: {
      const double a = 1.0 / (1.0 + t * t);
      return a * a;
    }
  }
  return 0.0;
}

void robust_weights(const Eigen::Ref<const Eigen::VectorXd>& residuals, const RobustWeighting& w, Eigen::Ref<Eigen::VectorXd> weights) {
  if (weights.size() != residuals.size())
    throw InvalidInputError("tracking::robust_weights: " + std::to_string(residuals.size()) + " residuals but " + std::to_string(weights.size()) + " weights");
  for (Eigen::Index i = 0; i < residuals.size(); ++i) weights[i] = robust_weight(residuals[i], w);
}

}  // namespace jointlimits::tracking

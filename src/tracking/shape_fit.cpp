#include "jointlimits/tracking/shape_fit.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "jointlimits/core/error.hpp"

namespace jointlimits::tracking {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

// Joints of the trunk: the root and every joint joined to it by fixed joints only.
std::vector<char> trunk_joints(const kinematics::Body& body) {
  std::vector<char> trunk(static_cast<std::size_t>(body.size()), 0);
  trunk[0] = 1;
  for (int j = 1; j < body.size(); ++j) {
    trunk[static_cast<std::size_t>(j)] =
        body.joint(j).type == kinematics::JointType::kFixed && trunk[static_cast<std::size_t>(body.parent(j))] ? 1 : 0;
  }
  return trunk;
}

// 2 ρ(r): the robust loss whose IRLS weight is robust_weight (w = ρ'(r) / r), so that a step that
// lowers Σ w r² with the weights held also lowers Σ 2 ρ(r) (majorisation), constant from the
// cut-off on (and for a non-finite r).
double robust_loss2(double r, const RobustWeighting& w) {
  if (!std::isfinite(r) || r >= w.cutoff) r = w.cutoff;
  const double t2 = (r / w.scale) * (r / w.scale);
  switch (w.kernel) {
    case RobustKernel::kLeastSquares: return r * r;
    case RobustKernel::kHuber: return std::abs(r) <= w.scale ? r * r : 2.0 * w.scale * std::abs(r) - w.scale * w.scale;
    case RobustKernel::kCauchy: return w.scale * w.scale * std::log1p(t2);
    case RobustKernel::kGemanMcClure: return r * r / (1.0 + t2);
  }
  return r * r;
}

}  // namespace

TrunkFit fit_trunk(const SoftBody& body, const kinematics::BodyPose& pose, const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                   const TrunkFitParams& params) {
  if (!std::isfinite(params.regularisation) || !(params.regularisation > 0.0) || !std::isfinite(params.min_gradient) ||
      !(params.min_gradient > 0.0) || params.max_iterations < 0) {
    throw InvalidInputError("tracking::fit_trunk: regularisation and min_gradient must be positive and finite, max_iterations ≥ 0");
  }
  (void)robust_weight(0.0, params.robust);  // validates the weighting
  const kinematics::Body& kb = body.body();
  kinematics::BodyData kin;
  kinematics::forward_kinematics(kb, pose, kin);  // checks the pose
  SoftBodyData data;
  body.prepare(kin, data);

  const std::vector<char> trunk = trunk_joints(kb);
  const std::vector<Metaball>& base = body.metaballs();
  TrunkFit out{body, {}, 0, 0, 0.0, 0.0, {}, {}};
  for (std::size_t i = 0; i < base.size(); ++i) {
    if (trunk[static_cast<std::size_t>(base[i].joint)]) out.metaballs.push_back(static_cast<int>(i));
  }
  if (out.metaballs.empty()) throw InvalidInputError("tracking::fit_trunk: the body has no metaball on its root or a fixed joint below it");
  out.shift.assign(out.metaballs.size(), Vector3d::Zero());
  out.scale.assign(out.metaballs.size(), Vector3d::Ones());

  // The trunk points and their normalisation, once.
  std::vector<Index> chosen;
  std::vector<double> normalisation;
  for (Index i = 0; i < points.cols(); ++i) {
    if (!points.col(i).allFinite()) continue;
    const PointDistance d = body.distance(data, points.col(i));
    if (d.segment < 0 || !trunk[static_cast<std::size_t>(d.segment)]) continue;
    chosen.push_back(i);
    normalisation.push_back(1.0 / std::max(d.gradient.norm(), params.min_gradient));
  }
  out.points = static_cast<int>(chosen.size());
  if (chosen.empty()) return out;
  const auto m = static_cast<Index>(chosen.size());
  Eigen::Matrix3Xd x(3, m);
  for (Index k = 0; k < m; ++k) x.col(k) = points.col(chosen[static_cast<std::size_t>(k)]);
  const Eigen::Map<const VectorXd> scale_of(normalisation.data(), m);

  const auto count = static_cast<Index>(out.metaballs.size());
  const Index np = 6 * count;
  auto make = [&](const VectorXd& p) {
    std::vector<Metaball> mb = base;
    for (Index k = 0; k < count; ++k) {
      Metaball& b = mb[static_cast<std::size_t>(out.metaballs[static_cast<std::size_t>(k)])];
      b.centre += p.segment<3>(6 * k);
      b.semi_axes = b.semi_axes.cwiseProduct(p.segment<3>(6 * k + 3).array().exp().matrix());
    }
    return SoftBody(kb, std::move(mb), body.params());
  };
  SoftBodyData scratch;
  auto residuals = [&](const VectorXd& p, VectorXd& r) {
    const SoftBody b = make(p);
    b.prepare(kin, scratch);
    r.resize(m);
    b.residuals(scratch, x, r);
    r.array() *= scale_of.array();
  };
  // The prior in metres of surface: a centre shift counts as itself, a log-scale s of semi-axis a
  // as a · s (the surface's move along that axis, to first order).
  const double mu2 = params.regularisation * params.regularisation * static_cast<double>(m);
  VectorXd prior2(np);
  for (Index k = 0; k < count; ++k) {
    const Vector3d& a = base[static_cast<std::size_t>(out.metaballs[static_cast<std::size_t>(k)])].semi_axes;
    prior2.segment<3>(6 * k).setOnes();
    prior2.segment<3>(6 * k + 3) = a.cwiseAbs2();
  }
  prior2 *= mu2;
  VectorXd p = VectorXd::Zero(np), r, w(m), trial_r;
  // The objective: Σ 2 ρ(r_i) + the prior. Each step solves the weighted normal equations with
  // the current weights (IRLS) and is kept only if the objective falls.
  auto cost = [&](const VectorXd& res, const VectorXd& at) {
    double sum = 0.0;
    for (Index i = 0; i < res.size(); ++i) sum += robust_loss2(res[i], params.robust);
    return sum + (prior2.array() * at.array().square()).sum();
  };
  residuals(p, r);
  out.cost_before = cost(r, p);
  double lambda = 1e-3;
  constexpr double kStep = 1e-5;
  MatrixXd jac(m, np);
  for (int it = 0; it < params.max_iterations; ++it) {
    residuals(p, r);
    robust_weights(r, params.robust, w);  // 0 for a non-finite residual
    const double current = cost(r, p);
    r = r.array().isFinite().select(r, 0.0);  // such a point then adds nothing to the equations
    for (Index q = 0; q < np; ++q) {
      VectorXd pq = p;
      pq[q] += kStep;
      residuals(pq, trial_r);
      jac.col(q) = ((trial_r - r) / kStep).array().isFinite().select((trial_r - r) / kStep, 0.0);
    }
    MatrixXd a = jac.transpose() * w.asDiagonal() * jac;
    a.diagonal() += prior2;
    const VectorXd g = jac.transpose() * (w.array() * r.array()).matrix() + prior2.cwiseProduct(p);
    bool taken = false;
    for (int h = 0; h < 10 && !taken; ++h) {
      MatrixXd damped = a;
      damped.diagonal() *= 1.0 + lambda;
      const VectorXd step = -damped.ldlt().solve(g);
      const VectorXd next = p + step;
      if (!next.allFinite()) break;
      residuals(next, trial_r);
      if (cost(trial_r, next) < current) {
        p = next;
        lambda = std::max(1e-6, lambda / 3.0);
        taken = true;
      } else {
        lambda *= 10.0;
      }
    }
    if (!taken) break;
    ++out.iterations;
  }
  residuals(p, r);
  out.cost_after = cost(r, p);
  for (Index k = 0; k < count; ++k) {
    out.shift[static_cast<std::size_t>(k)] = p.segment<3>(6 * k);
    out.scale[static_cast<std::size_t>(k)] = p.segment<3>(6 * k + 3).array().exp().matrix();
  }
  out.body = make(p);
  return out;
}

}  // namespace jointlimits::tracking

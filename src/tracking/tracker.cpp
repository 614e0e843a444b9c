#include "jointlimits/tracking/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "jointlimits/core/error.hpp"
#include "jointlimits/solver/limit_tasks.hpp"
#include "jointlimits/solver/projection.hpp"

namespace jointlimits::tracking {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using kinematics::BodyPose;
using limits::JointPose;

bool valid_depth_noise(const DepthNoise& n) {
  return n.centre.allFinite() && n.axis.allFinite() && n.axis.norm() > 0.0 && std::isfinite(n.focal_px) && n.focal_px > 0.0 &&
         std::isfinite(n.baseline_m) && n.baseline_m > 0.0 && std::isfinite(n.sigma_d_px) && n.sigma_d_px >= 0.0 &&
         std::isfinite(n.sigma_d_px / (n.focal_px * n.baseline_m)) && std::isfinite(n.surface_sigma) && n.surface_sigma > 0.0;
}

bool finite_params(const TrackerParams& p) {
  const solver::SolverParams& s = p.solver;
  return std::isfinite(p.step_tolerance) && std::isfinite(p.cost_tolerance) && std::isfinite(s.max_step) &&
         std::isfinite(s.min_damping) && std::isfinite(s.max_damping) && std::isfinite(s.singular_region) &&
         std::isfinite(s.inequality_target) && std::isfinite(p.robust.scale) && std::isfinite(p.robust.cutoff) &&
         std::isfinite(p.root_prior) && p.root_prior >= 0.0 && (!p.depth_noise || valid_depth_noise(*p.depth_noise));
}

}  // namespace

struct Tracker::Impl {
  SoftBody soft;
  std::shared_ptr<const limits::JointLimitModel> model;
  TrackerParams params;
  std::vector<LimitedJoint> limited;
  // A chain of limited joints (a top joint and the limited joints below it): one LimitTasks
  // over the model, in the chain's order (parents first).
  struct Chain {
    std::vector<std::size_t> members;  // indices into `limited`
    std::unique_ptr<solver::LimitTasks> tasks;
    std::unique_ptr<solver::Projector> projector;
  };
  std::vector<Chain> chains;
  int levels = 0;  // limit levels (the deepest chain's)

  Impl(SoftBody s, std::shared_ptr<const limits::JointLimitModel> m, TrackerParams p)
      : soft(std::move(s)), model(std::move(m)), params(p) {
    if (params.max_iterations < 0 || params.refit_iterations < 0 || params.halvings < 0 || params.limit_corrections < 0 ||
        !finite_params(params)) {
      throw InvalidInputError(
          "tracker: iterations, halvings and limit corrections must be ≥ 0, every parameter finite, the root prior ≥ 0, and the depth "
          "noise's axis non-zero, focal length, baseline and surface sigma > 0 and disparity sigma ≥ 0");
    }
    if (!model) return;
    const kinematics::Body& body = soft.body();
    std::vector<int> chain_of(static_cast<std::size_t>(body.size()), -1);
    std::vector<std::vector<std::string>> names;
    for (int j = 0; j < body.size(); ++j) {
      const kinematics::JointSpec& spec = body.joint(j);
      const limits::JointLimit* lim = spec.limit.empty() ? nullptr : model->find(spec.limit);
      if (lim == nullptr) continue;
      if (lim->dof() != body.joint_dof(j)) {
        throw InvalidInputError("tracker: body joint '" + spec.name + "' has " + std::to_string(body.joint_dof(j)) +
                                " DOF, its limit '" + spec.limit + "' " + std::to_string(lim->dof()));
      }
      if (lim->sequence() && !(*lim->sequence() == spec.sequence)) {
        throw InvalidInputError("tracker: body joint '" + spec.name + "' uses Euler sequence '" + spec.sequence.str() +
                                "', its limit '" + spec.limit + "' '" + lim->sequence()->str() + "'");
      }
      // The chain of the nearest limited ancestor, unless it already has a joint of this name.
      int chain = -1;
      for (int a = body.parent(j); a >= 0 && chain < 0; a = body.parent(a)) chain = chain_of[static_cast<std::size_t>(a)];
      if (chain >= 0) {
        const auto& n = names[static_cast<std::size_t>(chain)];
        if (std::find(n.begin(), n.end(), spec.limit) != n.end()) chain = -1;
      }
      if (chain < 0) {
        chain = static_cast<int>(chains.size());
        chains.emplace_back();
        names.emplace_back();
      }
      chain_of[static_cast<std::size_t>(j)] = chain;
      chains[static_cast<std::size_t>(chain)].members.push_back(limited.size());
      names[static_cast<std::size_t>(chain)].push_back(spec.limit);
      limited.push_back({j, spec.limit, chain});
    }
    for (std::size_t c = 0; c < chains.size(); ++c) {
      chains[c].tasks = std::make_unique<solver::LimitTasks>(*model, names[c]);
      chains[c].projector = std::make_unique<solver::Projector>(*model, names[c]);
      levels = std::max(levels, chains[c].tasks->levels());
    }
  }

  // The chain's joints as limit poses (model coordinates: mirrored joints store them so).
  void chain_poses(const Chain& chain, const BodyPose& pose, std::vector<JointPose>& out) const {
    out.clear();
    for (std::size_t m : chain.members) {
      const int j = limited[m].body_joint;
      const kinematics::JointState& s = pose.joints[static_cast<std::size_t>(j)];
      switch (soft.body().joint(j).type) {
        case kinematics::JointType::kBall: out.push_back(JointPose::of_rotation(s.rotation)); break;
        case kinematics::JointType::kEuler2: out.push_back(JointPose::of_angles(s.angles[0], s.angles[1])); break;
        default: out.push_back(JointPose::of_angle(s.angles[0])); break;
      }
    }
  }

  std::vector<double> margins(const BodyPose& pose) const {
    std::vector<double> out(limited.size(), std::numeric_limits<double>::infinity());
    std::vector<JointPose> poses;
    for (const Chain& chain : chains) {
      chain_poses(chain, pose, poses);
      for (std::size_t k = 0; k < chain.members.size(); ++k) out[chain.members[k]] = chain.tasks->margin(poses, k);
    }
    return out;
  }

  // The limit levels at `pose` in the body's tangent layout: level l stacks every chain's level l.
  void limit_levels(const BodyPose& pose, std::vector<solver::Task>& out) const {
    const int n = soft.body().dof();
    out.assign(static_cast<std::size_t>(levels), solver::Task{});
    std::vector<JointPose> poses;
    for (int l = 0; l < levels; ++l) {
      out[static_cast<std::size_t>(l)].name = "limits, level " + std::to_string(l);
      out[static_cast<std::size_t>(l)].kind = solver::TaskKind::kInequality;
    }
    // Rows per level first, then fill.
    std::vector<Eigen::Index> rows(static_cast<std::size_t>(levels), 0);
    std::vector<std::vector<solver::Task>> per_chain(chains.size());
    for (std::size_t c = 0; c < chains.size(); ++c) {
      chain_poses(chains[c], pose, poses);
      chains[c].tasks->linearise(poses, per_chain[c]);
      for (int l = 0; l < chains[c].tasks->levels(); ++l) rows[static_cast<std::size_t>(l)] += per_chain[c][static_cast<std::size_t>(l)].error.size();
    }
    for (int l = 0; l < levels; ++l) {
      solver::Task& t = out[static_cast<std::size_t>(l)];
      t.jacobian.setZero(rows[static_cast<std::size_t>(l)], n);
      t.error.resize(rows[static_cast<std::size_t>(l)]);
    }
    std::vector<Eigen::Index> next(static_cast<std::size_t>(levels), 0);
    for (std::size_t c = 0; c < chains.size(); ++c) {
      const solver::LimitTasks& tasks = *chains[c].tasks;
      for (int l = 0; l < tasks.levels(); ++l) {
        const solver::Task& src = per_chain[c][static_cast<std::size_t>(l)];
        solver::Task& dst = out[static_cast<std::size_t>(l)];
        Eigen::Index& r0 = next[static_cast<std::size_t>(l)];
        for (Eigen::Index r = 0; r < src.error.size(); ++r) {
          dst.error(r0 + r) = src.error(r);
          for (std::size_t k = 0; k < chains[c].members.size(); ++k) {
            const int j = limited[chains[c].members[k]].body_joint;
            const int d = tasks.joint_dof(k);
            dst.jacobian.row(r0 + r).segment(soft.body().tangent_offset(j), d) = src.jacobian.row(r).segment(tasks.offset(k), d);
          }
        }
        r0 += src.error.size();
      }
    }
  }

  // Projects every invalid chain onto its valid set.
  bool project(BodyPose& pose) const {
    bool changed = false;
    std::vector<JointPose> poses;
    for (const Chain& chain : chains) {
      chain_poses(chain, pose, poses);
      if (chain.tasks->valid(poses)) continue;
      const solver::FrameProjection p = chain.projector->project(poses);
      if (!p.made_valid) continue;
      changed = true;
      for (std::size_t k = 0; k < chain.members.size(); ++k) {
        kinematics::JointState& s = pose.joints[static_cast<std::size_t>(limited[chain.members[k]].body_joint)];
        if (p.poses[k].dof == 3) {
          s.rotation = p.poses[k].rotation;
        } else {
          s.angles.head(p.poses[k].dof) = p.poses[k].angles.head(p.poses[k].dof);
        }
      }
    }
    return changed;
  }
};

Tracker::Tracker(SoftBody body, std::shared_ptr<const limits::JointLimitModel> model, TrackerParams params)
    : impl_(std::make_unique<Impl>(std::move(body), std::move(model), params)) {}
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

const SoftBody& Tracker::soft_body() const { return impl_->soft; }
const TrackerParams& Tracker::params() const { return impl_->params; }
const std::vector<LimitedJoint>& Tracker::limited_joints() const { return impl_->limited; }
std::vector<double> Tracker::margins(const BodyPose& pose) const {
  kinematics::check_pose(body(), pose);
  return impl_->margins(pose);
}
bool Tracker::valid(const BodyPose& pose) const {
  const std::vector<double> m = margins(pose);
  return std::all_of(m.begin(), m.end(), [](double g) { return g >= 0.0; });
}

FrameFit Tracker::fit(const BodyPose& start, const Eigen::Ref<const Eigen::Matrix3Xd>& points) const {
  const Impl& m = *impl_;
  const kinematics::Body& body = m.soft.body();
  const TrackerParams& p = m.params;
  kinematics::check_pose(body, start);
  const int n = body.dof();
  const Eigen::Index count = points.cols();

  // Non-finite points are dropped once (the soft body would give them weight 0 anyway).
  Eigen::Matrix3Xd x(3, count);
  Eigen::Index kept = 0;
  for (Eigen::Index i = 0; i < count; ++i) {
    if (points.col(i).allFinite()) x.col(kept++) = points.col(i);
  }
  x.conservativeResize(3, kept);

  kinematics::BodyData kin;
  SoftBodyData data;
  VectorXd r(kept), w(kept), r_trial(kept);
  MatrixXd J(kept, n);
  auto place = [&](const BodyPose& pose) {
    kinematics::forward_kinematics(body, pose, kin);
    m.soft.prepare(kin, data);
  };
  auto weighted_cost = [&](const VectorXd& res) { return (w.array() * res.array().square()).sum(); };
  auto worst_violation = [&](const BodyPose& pose) {
    double v = 0.0;
    for (double g : m.margins(pose)) v = std::max(v, -g);
    return v;
  };

  // Per-point normalisation (metric residuals): r_i ← ψ_i · scale_i, scale_i = 1 / |∇_x ψ_i|,
  // ψ_i = D_i, or SoftBody::radial(D_i) (radial_residuals), whose rows are ψ'(D_i) ∂D_i/∂θ.
  // A trial is evaluated with its Jacobian at once (the first trial is usually accepted) into
  // the *_trial buffers, its cost taken with the current scale; an accepted trial's evaluation
  // then becomes the current one, exactly what evaluating again at the new pose would give.
  const bool radial = p.metric_residuals && p.radial_residuals;
  VectorXd scale = VectorXd::Ones(kept), slope = VectorXd::Ones(kept), gradient_norms, d_trial(kept), norms_trial;
  MatrixXd J_trial(kept, n);
  // Depth noise: per point its σ_Z and viewing direction (the points do not move); the skin's
  // gradients at the evaluated pose.
  const std::optional<DepthNoise>& noise = p.depth_noise;
  VectorXd sigma_z;
  Eigen::Matrix3Xd ray, gradients, gradients_trial;
  if (noise) {
    const Eigen::Vector3d axis = noise->axis.normalized();
    sigma_z.resize(kept);
    ray.resize(3, kept);
    for (Eigen::Index i = 0; i < kept; ++i) {
      const Eigen::Vector3d v = x.col(i) - noise->centre;
      const double length = v.norm();
      const double depth = v.dot(axis) > 0.0 ? v.dot(axis) : length;
      sigma_z[i] = depth * depth * noise->sigma_d_px / (noise->focal_px * noise->baseline_m);
      ray.col(i) = length > 0.0 ? Eigen::Vector3d(v / length) : Eigen::Vector3d::Zero();
    }
  }
  auto evaluate_raw = [&](VectorXd& d, MatrixXd& jac, VectorXd& norms) {
    m.soft.evaluate(data, x, d, jac, p.metric_residuals ? &norms : nullptr, noise ? &gradients_trial : nullptr);
  };
  // ψ(D) of raw distances, into `out` (which may be `d`).
  auto residual_of = [&](const VectorXd& d, VectorXd& out, VectorXd* slopes) {
    out.resize(d.size());
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      double k = 1.0;
      out[i] = m.soft.radial(d[i], &k);
      if (slopes != nullptr) (*slopes)[i] = k;
    }
  };
  // r, J and w from a raw evaluation (D and ∂D/∂θ), taking its scale.
  auto adopt = [&](VectorXd& d, MatrixXd& jac, VectorXd& norms) {
    r.swap(d);
    J.swap(jac);
    if (p.metric_residuals) {
      gradient_norms.swap(norms);
      if (radial) residual_of(r, r, &slope);
      scale = slope.cwiseProduct(gradient_norms).cwiseMax(p.min_gradient).cwiseInverse();
      r.array() *= scale.array();
      J = scale.cwiseProduct(slope).asDiagonal() * J;
    }
    robust_weights(r, p.robust, w);
    if (noise) {
      gradients.swap(gradients_trial);
      const double s2 = noise->surface_sigma * noise->surface_sigma;
      for (Eigen::Index i = 0; i < kept; ++i) {
        const double g = gradients.col(i).norm();
        if (!(g > 0.0)) continue;
        const double along = sigma_z[i] * gradients.col(i).dot(ray.col(i)) / g;  // σ_Z (n·v)
        w[i] *= s2 / (s2 + along * along);
      }
    }
  };
  auto evaluate = [&]() {
    evaluate_raw(d_trial, J_trial, norms_trial);
    adopt(d_trial, J_trial, norms_trial);
  };

  FrameFit out;
  BodyPose pose = start;
  const bool enforce = p.enforce_limits && !m.chains.empty();
  if (enforce && p.project_start && worst_violation(pose) > 0.0) out.start_projected = m.project(pose);
  place(pose);
  evaluate();
  std::vector<solver::Task> levels, correction;
  // A step scaled down to at most solver.max_step (|Δθ|₂).
  auto capped = [&](const VectorXd& step) -> VectorXd {
    const double norm = step.norm();
    return norm > p.solver.max_step ? VectorXd(step * (p.solver.max_step / norm)) : step;
  };
  // Up to `iterations` steps from `pose` (placed and evaluated).
  auto iterate = [&](int iterations) {
    for (int it = 0; it < iterations; ++it) {
      const double cost = weighted_cost(r);
      levels.clear();
      if (enforce) m.limit_levels(pose, levels);
      solver::Task& dataterm = levels.emplace_back();
      dataterm.name = "data";
      dataterm.kind = solver::TaskKind::kEquality;
      const VectorXd sw = w.array().sqrt();
      const int prior_rows = p.root_prior > 0.0 && body.joint(0).type == kinematics::JointType::kFree ? 6 : 0;
      dataterm.jacobian.resize(kept + prior_rows, n);
      dataterm.jacobian.topRows(kept).noalias() = sw.asDiagonal() * J;
      dataterm.error.resize(kept + prior_rows);
      dataterm.error.head(kept) = -(sw.array() * r.array()).matrix();
      if (prior_rows > 0) {
        const double mu = std::sqrt(static_cast<double>(kept)) * p.root_prior;
        const VectorXd away = kinematics::difference(body, start, pose).head<6>();
        dataterm.jacobian.bottomRows(6).setZero();
        dataterm.jacobian.bottomRows(6).leftCols(6) = mu * MatrixXd::Identity(6, 6);
        dataterm.error.tail(6) = -mu * away;
      }
      const solver::StepResult step = solver::step(levels, n, p.solver, p.rule);
      if (step.delta.size() != n) break;
      VectorXd delta = capped(step.delta);
      if (delta.norm() < p.step_tolerance) break;
      // A trial may leave the limits no more violated than the pose is; a valid pose (g ≥ 0 on
      // every row) stays exactly valid, as FrameFit::valid counts it.
      const double violation = enforce ? worst_violation(pose) : 0.0;
      const double allowed = violation > 0.0 ? violation + 1e-12 : 0.0;
      bool taken = false;
      double trial_cost = cost;
      BodyPose trial;
      for (int h = 0; h <= p.halvings; ++h, delta *= 0.5) {
        trial = kinematics::retract(body, pose, delta);
        double trial_violation = enforce ? worst_violation(trial) : 0.0;
        // A step along a curved boundary leaves the valid set by a second-order amount that
        // halving only shrinks; the limit levels alone, linearised at the trial, take it back
        // (the least change that restores their rows, in priority order; capped like a step).
        for (int c = 0; c < p.limit_corrections && trial_violation > allowed; ++c) {
          correction.clear();
          m.limit_levels(trial, correction);
          const solver::StepResult back = solver::step(correction, n, p.solver, p.rule);
          if (back.delta.size() != n || !back.delta.allFinite()) break;
          trial = kinematics::retract(body, trial, capped(back.delta));
          trial_violation = worst_violation(trial);
        }
        place(trial);
        evaluate_raw(d_trial, J_trial, norms_trial);
        if (radial) {
          residual_of(d_trial, r_trial, nullptr);
          r_trial.array() *= scale.array();
        } else {
          r_trial = d_trial.cwiseProduct(scale);
        }
        trial_cost = weighted_cost(r_trial);
        if (trial_cost < cost && trial_violation <= allowed) {
          taken = true;
          break;
        }
      }
      if (!taken) {
        place(pose);  // back to the accepted pose
        break;
      }
      pose = std::move(trial);
      ++out.iterations;
      adopt(d_trial, J_trial, norms_trial);  // `data` is placed at the accepted trial
      if (delta.norm() < p.step_tolerance || cost - trial_cost < p.cost_tolerance * cost) break;
    }
  };
  iterate(p.max_iterations);
  if (enforce && p.project_invalid && worst_violation(pose) > 0.0 && m.project(pose)) {
    out.projected = true;
    place(pose);
    evaluate();
    // From the projected (valid) pose the data pulls again, inside the valid set: the line search
    // refuses every trial that leaves it.
    iterate(p.refit_iterations);
  }
  out.cost = weighted_cost(r);
  double sum = 0.0;
  for (Eigen::Index i = 0; i < kept; ++i) {
    if (w(i) > 0.0) {
      ++out.inliers;
      sum += std::abs(r(i));
    }
  }
  out.mean_abs_distance = out.inliers > 0 ? sum / out.inliers : 0.0;
  out.margins = m.margins(pose);
  out.valid = std::all_of(out.margins.begin(), out.margins.end(), [](double g) { return g >= 0.0; });
  out.pose = std::move(pose);
  return out;
}

}  // namespace jointlimits::tracking

#include "jointlimits/solver/limit_tasks.hpp"

#include <algorithm>
#include <cmath>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::solver {

LimitTasks::LimitTasks(const limits::JointLimitModel& model, std::vector<std::string> joints) : joints_(std::move(joints)) {
  if (joints_.empty()) throw InvalidInputError("limit tasks: no joint");
  const std::size_t n = joints_.size();
  limit_.resize(n);
  coupling_.assign(n, nullptr);
  dof_.resize(n);
  offset_.resize(n);
  parent_.assign(n, -1);
  level_.assign(n, -1);
  for (std::size_t j = 0; j < n; ++j) {
    if (std::find(joints_.begin(), joints_.begin() + static_cast<std::ptrdiff_t>(j), joints_[j]) !=
        joints_.begin() + static_cast<std::ptrdiff_t>(j)) {
      throw InvalidInputError("limit tasks: joint '" + joints_[j] + "' is listed twice");
    }
    const limits::JointLimit* l = model.find(joints_[j]);
    if (l == nullptr) throw InvalidInputError("limit tasks: joint '" + joints_[j] + "' is not in the model");
    limit_[j] = l;
    dof_[j] = l->dof();
    offset_[j] = dof_total_;
    dof_total_ += dof_[j];
  }
  for (std::size_t j = 0; j < n; ++j) {
    const limits::Coupling* c = model.coupling_of(joints_[j]);
    if (c == nullptr) continue;
    const auto it = std::find(joints_.begin(), joints_.end(), c->parent());
    if (it == joints_.end()) continue;
    coupling_[j] = c;
    parent_[j] = static_cast<int>(it - joints_.begin());
  }
  // Levels: a joint's depth in the chain of solved parents (the model's couplings have no cycle).
  for (std::size_t j = 0; j < n; ++j) {
    int depth = 0;
    for (int p = parent_[j]; p >= 0; p = parent_[static_cast<std::size_t>(p)]) ++depth;
    level_[j] = depth;
    if (static_cast<std::size_t>(depth) >= by_level_.size()) by_level_.resize(static_cast<std::size_t>(depth) + 1);
    by_level_[static_cast<std::size_t>(depth)].push_back(static_cast<int>(j));
  }
}

void LimitTasks::linearise(std::span<const limits::JointPose> poses, std::vector<Task>& out) const {
  if (poses.size() != joints_.size()) {
    throw InvalidInputError("limit tasks: " + std::to_string(poses.size()) + " poses for " + std::to_string(joints_.size()) + " joints");
  }
  if (out.size() < by_level_.size()) out.resize(by_level_.size());
  for (std::size_t level = 0; level < by_level_.size(); ++level) {
    const std::vector<int>& members = by_level_[level];
    int rows = 0;
    for (int j : members) rows += parent_[static_cast<std::size_t>(j)] >= 0 ? 2 : 1;
    Task& t = out[level];
    if (t.name.empty()) t.name = "limits level " + std::to_string(level);
    t.kind = TaskKind::kInequality;
    t.jacobian.setZero(rows, dof_total_);
    t.error.resize(rows);
    int r = 0;
    for (int ji : members) {
      const auto j = static_cast<std::size_t>(ji);
      const int o = offset_[j];
      const int d = dof_[j];
      if (parent_[j] < 0) {
        const limits::JointEvaluation e = limit_[j]->evaluate(poses[j]);
        t.error[r] = e.value - e.iso;
        t.jacobian.block(r, o, 1, d) = e.gradient.head(d).transpose();
        ++r;
        continue;
      }
      const auto p = static_cast<std::size_t>(parent_[j]);
      const limits::CoupledEvaluation e = coupling_[j]->evaluate(poses[p], poses[j], limit_[j]);
      t.error[r] = e.own->value - e.own->iso;
      t.jacobian.block(r, o, 1, d) = e.own->gradient.head(d).transpose();
      ++r;
      t.error[r] = e.child.value - e.child.iso;
      t.jacobian.block(r, o, 1, d) = e.child.gradient.head(d).transpose();
      t.jacobian.block(r, offset_[p], 1, dof_[p]) = e.parent_gradient.head(dof_[p]).transpose();
      ++r;
    }
  }
}

void LimitTasks::apply(std::span<limits::JointPose> poses, const Eigen::VectorXd& delta) const {
  for (std::size_t j = 0; j < joints_.size(); ++j) {
    const int o = offset_[j];
    if (dof_[j] == 3) {
      poses[j].rotation = rotation::plus(poses[j].rotation, delta.segment<3>(o));
    } else {
      poses[j].angles.head(dof_[j]) += delta.segment(o, dof_[j]);
    }
  }
}

double LimitTasks::margin(std::span<const limits::JointPose> poses, std::size_t j) const {
  if (parent_[j] < 0) return limit_[j]->value(poses[j]) - limit_[j]->iso();
  double own = 0.0;
  const double conditioned = coupling_[j]->value(poses[static_cast<std::size_t>(parent_[j])], poses[j], limit_[j], &own);
  return std::min(own, conditioned) - limit_[j]->iso();
}

double LimitTasks::margin(std::span<const limits::JointPose> poses, std::size_t j, double alive) const {
  const double iso = limit_[j]->iso();
  const double own = limit_[j]->value(poses[j]);
  // min(own, c) − iso ≤ own − iso, and rounding keeps the order: when (own − iso) + iso fails the
  // test, so does the margin's.
  if (parent_[j] < 0 || !((own - iso) + iso >= alive)) return own - iso;
  const double conditioned = coupling_[j]->value(poses[static_cast<std::size_t>(parent_[j])], poses[j]);
  return std::min(own, conditioned) - iso;
}

bool LimitTasks::valid(std::span<const limits::JointPose> poses, std::size_t j) const {
  // The own limit first: when it fails, the (costlier) conditioned one is not needed.
  const double iso = limit_[j]->iso();
  if (!(limit_[j]->value(poses[j]) >= iso)) return false;
  if (parent_[j] < 0) return true;
  return coupling_[j]->value(poses[static_cast<std::size_t>(parent_[j])], poses[j]) >= iso;
}

bool LimitTasks::valid(const limits::JointPose& child, std::size_t j, const limits::ConditionedLimit& conditioned) const {
  const double iso = limit_[j]->iso();
  return limit_[j]->value(child) >= iso && conditioned.value(child) >= iso;
}

bool LimitTasks::valid(std::span<const limits::JointPose> poses) const {
  for (std::size_t j = 0; j < joints_.size(); ++j) {
    if (!valid(poses, j)) return false;
  }
  return true;
}

Eigen::Matrix3d right_jacobian_inverse(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  Eigen::Matrix3d k;
  k << 0.0, -phi.z(), phi.y(), phi.z(), 0.0, -phi.x(), -phi.y(), phi.x(), 0.0;
  // Coefficient of [φ]×²: 1/θ² − (1 + cos θ) / (2 θ sin θ); its series 1/12 + θ²/720 near 0.
  double c = 1.0 / 12.0 + theta * theta / 720.0;
  if (theta > 1e-4) {
    const double s = std::sin(theta);
    c = std::abs(s) > 1e-12 ? 1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * s) : c;
  }
  return Eigen::Matrix3d::Identity() + 0.5 * k + c * k * k;
}

}  // namespace jointlimits::solver

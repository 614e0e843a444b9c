#include "jointlimits/limits/joint_limit.hpp"

#include <algorithm>
#include <cmath>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "../rotation/canonicalize_inline.hpp"

namespace jointlimits::limits {
namespace {

void check_name(const std::string& name) {
  if (name.empty()) throw InvalidInputError("joint limit: empty joint name");
}

void check_sequence(const std::string& name, const rotation::EulerSequence& seq, int dof) {
  if (seq.size() != dof) {
    throw InvalidInputError("joint '" + name + "': Euler sequence '" + seq.str() + "' has " +
                            std::to_string(seq.size()) + " axes, the joint has " +
                            std::to_string(dof) + " DOF");
  }
}

}  // namespace

const char* kind_name(JointKind k) {
  switch (k) {
    case JointKind::kInterval: return "interval";
    case JointKind::kEulerField: return "euler_field";
    case JointKind::kQuaternionField: return "quaternion_field";
  }
  return "unknown";
}

JointLimit JointLimit::interval(std::string name, rotation::EulerSequence sequence, Interval range) {
  check_name(name);
  check_sequence(name, sequence, 1);
  if (!std::isfinite(range.lower) || !std::isfinite(range.upper) || range.lower > range.upper) {
    throw InvalidInputError("joint '" + name + "': interval must be finite with lower ≤ upper");
  }
  JointLimit j;
  j.name_ = std::move(name);
  j.kind_ = JointKind::kInterval;
  j.sequence_ = sequence;
  j.data_ = range;
  return j;
}

JointLimit JointLimit::euler_field(std::string name, rotation::EulerSequence sequence, field::Field2 f) {
  check_name(name);
  check_sequence(name, sequence, 2);
  if (f.empty()) throw InvalidInputError("joint '" + name + "': empty field");
  JointLimit j;
  j.name_ = std::move(name);
  j.kind_ = JointKind::kEulerField;
  j.sequence_ = sequence;
  j.data_ = std::move(f);
  return j;
}

JointLimit JointLimit::quaternion_field(std::string name, field::Field3 f) {
  check_name(name);
  if (f.empty()) throw InvalidInputError("joint '" + name + "': empty field");
  JointLimit j;
  j.name_ = std::move(name);
  j.kind_ = JointKind::kQuaternionField;
  j.data_ = std::move(f);
  return j;
}

int JointLimit::dof() const {
  switch (kind_) {
    case JointKind::kInterval: return 1;
    case JointKind::kEulerField: return 2;
    case JointKind::kQuaternionField: return 3;
  }
  return 0;
}

double JointLimit::iso() const {
  if (const field::Field2* f = as_field2()) return f->params().iso;
  if (const field::Field3* f = as_field3()) return f->params().iso;
  return 0.0;
}

JointEvaluation JointLimit::evaluate(const Eigen::Quaterniond& q) const {
  const field::Field3* f = as_field3();
  if (f == nullptr) {
    throw InvalidInputError("joint '" + name_ + "' has " + std::to_string(dof()) +
                            " DOF; evaluate it with angles, not a quaternion");
  }
  const Eigen::Quaterniond qc = rotation::detail::canonicalize_inline(q);
  return from_sample(f->evaluate(qc.vec()), qc);
}

JointEvaluation JointLimit::from_sample(const field::FieldSample<3>& s, const Eigen::Quaterniond& canonical) const {
  JointEvaluation out;
  out.value = s.value;
  out.iso = iso();
  out.valid = s.value >= out.iso;
  // ∂F/∂δ for q' = q ⊗ exp(δ): the embedding's Jacobian maps the tangent step to (qx, qy, qz).
  out.gradient = rotation::embed_jacobian(canonical).transpose() * s.gradient;
  return out;
}

JointEvaluation JointLimit::from_sample(const field::FieldSample<2>& s) const {
  JointEvaluation out;
  out.value = s.value;
  out.iso = iso();
  out.valid = s.value >= out.iso;
  out.gradient.head<2>() = s.gradient;
  return out;
}

JointEvaluation JointLimit::evaluate_angles(const Eigen::Ref<const Eigen::VectorXd>& a) const {
  if (kind_ == JointKind::kQuaternionField) {
    throw InvalidInputError("joint '" + name_ + "' has 3 DOF; evaluate it with a quaternion");
  }
  if (a.size() != dof()) {
    throw InvalidInputError("joint '" + name_ + "': expected " + std::to_string(dof()) +
                            " angles, got " + std::to_string(a.size()));
  }
  JointEvaluation out;
  if (const Interval* r = as_interval()) {
    const double lo = a[0] - r->lower;
    const double hi = r->upper - a[0];
    out.value = std::min(lo, hi);
    out.iso = 0.0;
    out.gradient[0] = lo <= hi ? 1.0 : -1.0;
  } else {
    return from_sample(std::get<field::Field2>(data_).evaluate(Eigen::Vector2d(a[0], a[1])));
  }
  out.valid = out.value >= out.iso;
  return out;
}

Eigen::Vector3d JointPose::point() const {
  if (dof == 3) return rotation::detail::canonicalize_inline(rotation).vec();  // embed(rotation), normalised once
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  p.head(std::clamp(dof, 0, 2)) = angles.head(std::clamp(dof, 0, 2));
  return p;
}

JointEvaluation JointLimit::evaluate(const JointPose& pose) const {
  if (pose.dof != dof()) {
    throw InvalidInputError("joint '" + name_ + "' has " + std::to_string(dof()) + " DOF; got a pose with " +
                            std::to_string(pose.dof));
  }
  if (pose.dof == 3) return evaluate(pose.rotation);
  return evaluate_angles(pose.angles.head(pose.dof));
}

double JointLimit::value(const JointPose& pose) const {
  if (pose.dof != dof()) {
    throw InvalidInputError("joint '" + name_ + "' has " + std::to_string(dof()) + " DOF; got a pose with " +
                            std::to_string(pose.dof));
  }
  if (const field::Field2* f = as_field2()) return f->value(pose.angles);
  if (const field::Field3* f = as_field3()) {
    return f->value(rotation::detail::canonicalize_inline(pose.rotation).vec());
  }
  const Interval& r = std::get<Interval>(data_);
  return std::min(pose.angles[0] - r.lower, r.upper - pose.angles[0]);
}

}  // namespace jointlimits::limits

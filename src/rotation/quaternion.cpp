#include "jointlimits/rotation/quaternion.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "canonicalize_inline.hpp"
#include "jointlimits/core/error.hpp"

namespace jointlimits::rotation {

Eigen::Quaterniond detail::canonicalize_general(const Eigen::Quaterniond& q) {
  const Eigen::Vector4d c = q.coeffs();
  if (!c.allFinite()) throw InvalidInputError("canonicalize: quaternion has a non-finite component");
  // Plain norm when the squared norm is comfortably representable (every practical input);
  // stableNorm only for huge or tiny components, where squaring would overflow or underflow.
  const double n2 = c.squaredNorm();
  const double n = n2 > 1e-200 && n2 < 1e200 ? std::sqrt(n2) : c.stableNorm();
  if (n < 1e-12) throw InvalidInputError("canonicalize: quaternion norm is zero");
  Eigen::Quaterniond r(c / n);
  bool flip = r.w() < 0.0;
  if (r.w() == 0.0) {
    for (int i = 0; i < 3; ++i) {
      const double v = r.vec()[i];
      if (v != 0.0) {
        flip = v < 0.0;
        break;
      }
    }
  }
  if (flip) r.coeffs() = -r.coeffs();
  if (r.w() == 0.0) r.w() = 0.0;  // +0, never -0, so q and -q give bit-identical results
  return r;
}

Eigen::Quaterniond canonicalize(const Eigen::Quaterniond& q) { return detail::canonicalize_inline(q); }

Eigen::Vector3d embed(const Eigen::Quaterniond& q) { return detail::canonicalize_inline(q).vec(); }

Eigen::Quaterniond unembed(const Eigen::Vector3d& p) {
  if (!p.allFinite()) throw InvalidInputError("unembed: point has a non-finite component");
  const double n2 = p.squaredNorm();
  if (n2 > (1.0 + 1e-6) * (1.0 + 1e-6)) {
    std::ostringstream s;
    s << "unembed: point norm " << std::sqrt(n2) << " exceeds 1";
    throw InvalidInputError(s.str());
  }
  if (n2 >= 1.0) {
    const Eigen::Vector3d u = p / std::sqrt(n2);
    return Eigen::Quaterniond(0.0, u.x(), u.y(), u.z());
  }
  return Eigen::Quaterniond(std::sqrt(1.0 - n2), p.x(), p.y(), p.z());
}

Eigen::Quaterniond exp(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const double theta = std::sqrt(theta2);
  double w = 0.0;
  double s = 0.0;  // sin(θ/2)/θ
  if (theta < 1e-4) {
    w = 1.0 - theta2 / 8.0;
    s = 0.5 - theta2 / 48.0;
  } else {
    w = std::cos(0.5 * theta);
    s = std::sin(0.5 * theta) / theta;
  }
  Eigen::Quaterniond q(w, s * phi.x(), s * phi.y(), s * phi.z());
  q.normalize();
  return q;
}

Eigen::Vector3d log(const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond c = canonicalize(q);
  const double vn = c.vec().norm();
  if (vn < 1e-10) {
    // θ ≈ 2 |v| near identity; first-order exact.
    return 2.0 * c.vec() / std::max(c.w(), 1e-300);
  }
  const double theta = 2.0 * std::atan2(vn, c.w());  // in [0, π]
  return (theta / vn) * c.vec();
}

Eigen::Quaterniond plus(const Eigen::Quaterniond& q, const Eigen::Vector3d& delta) {
  return (q * exp(delta)).normalized();
}

double angular_distance(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // For unit quaternions with a·b = cos(θ/2) ≥ 0 (sign-aligned), |a − b| = 2 sin(θ/4) and
  // |a + b| = 2 cos(θ/4), so θ = 4 atan2(|a − b|, |a + b|); accurate at both ends, unlike
  // 2 acos(|a·b|).
  Eigen::Vector4d av = a.normalized().coeffs();
  Eigen::Vector4d bv = b.normalized().coeffs();
  if (av.dot(bv) < 0.0) bv = -bv;
  return 4.0 * std::atan2((av - bv).norm(), (av + bv).norm());
}

Eigen::Matrix3d embed_jacobian(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d v = q.vec();
  Eigen::Matrix3d vx;
  vx << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return 0.5 * (q.w() * Eigen::Matrix3d::Identity() + vx);
}

}  // namespace jointlimits::rotation

#pragma once
/// @file
/// rotation::canonicalize for the library's own hot paths (every field query of a ball joint
/// starts with it): the common case inline, the rest out of line. Internal: the public
/// canonicalize() stays a function of the library, compiled with the library's flags, so a
/// program built with, say, -ffast-math still gets its checks and its bits.

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace jointlimits::rotation::detail {

/// canonicalize() in full: the checks, the stable norm of tiny or huge quaternions, w == 0.
[[nodiscard]] Eigen::Quaterniond canonicalize_general(const Eigen::Quaterniond& q);

/// canonicalize(q): a finite quaternion of practical norm whose normalised w is not 0 here, with
/// the general path's arithmetic (q / |q|, then the sign), so both give the same bits
/// (QuaternionCanonicalize.InlinePathGivesTheGeneralPathsBits); everything else by the general path.
[[nodiscard]] inline Eigen::Quaterniond canonicalize_inline(const Eigen::Quaterniond& q) {
  const double n2 = q.coeffs().squaredNorm();  // NaN or ∞ for a non-finite component
  if (n2 >= 1e-24 && n2 < 1e200) {
    Eigen::Quaterniond r(q.coeffs() / std::sqrt(n2));
    if (r.w() != 0.0) {
      if (r.w() < 0.0) r.coeffs() = -r.coeffs();
      return r;
    }
  }
  return canonicalize_general(q);
}

}  // namespace jointlimits::rotation::detail

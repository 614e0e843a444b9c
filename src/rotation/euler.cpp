#include "jointlimits/rotation/euler.hpp"

#include <cctype>
#include <cmath>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::rotation {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Quaterniond axis_rotation(Axis a, double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis_vector(a)));
}

int third_axis(int i, int j) { return 3 - i - j; }

// +1 if (i, j, 3 - i - j) is an even (cyclic) permutation of (0, 1, 2), −1 if odd.
double parity(int i, int j) { return ((j - i + 3) % 3 == 1) ? 1.0 : -1.0; }

Eigen::Matrix3d axis_matrix(int n, double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::Unit(n)).toRotationMatrix();
}

// The angle of the rotation about axis n closest to M (exact when M = R_n(θ)): with (n, p, r)
// cyclic, R_n(θ) has cos θ at (p, p), (r, r) and sin θ at (r, p), −sin θ at (p, r).
double angle_about(int n, const Eigen::Matrix3d& M) {
  const int p = (n + 1) % 3;
  const int r = (n + 2) % 3;
  return std::atan2(M(r, p) - M(p, r), M(p, p) + M(r, r));
}

// Decomposes R = R_i(a) R_j(b) R_k(c) for intrinsic axes (i, j, k), k == i for proper Euler.
// At a gimbal singularity only a + c (or a − c) is determined: zero_last selects c = 0,
// otherwise a = 0.
EulerDecomposition decompose_intrinsic(int i, int j, int k, const Eigen::Matrix3d& R,
                                       bool zero_last) {
  EulerDecomposition out;
  const bool proper = (k == i);
  const int kk = proper ? third_axis(i, j) : k;
  const double s = parity(i, j);
  double a = 0.0;
  double b = 0.0;
  double c = 0.0;
  // Flagged when |cos b| (Tait-Bryan) or |sin b| (proper) is below this. Exact singular
  // inputs give ~1e-16 after rounding; dropping the last angle then costs at most
  // kLock · |c| ≈ 3e-12 rad, while outside the threshold the decomposition is exact.
  constexpr double kLock = 1e-12;
  // The middle angle from atan2 rather than asin / acos: accurate also next to the
  // singularity, where asin(1 − ε) loses half the digits.
  if (!proper) {
    const double cb = std::hypot(R(i, i), R(i, j));
    b = std::atan2(s * R(i, k), cb);
    out.gimbal_lock = !(cb > kLock);
    if (!out.gimbal_lock) a = std::atan2(-s * R(j, k), R(k, k));
  } else {
    const double sb = std::hypot(R(i, j), R(i, kk));
    b = std::atan2(sb, R(i, i));
    out.gimbal_lock = !(sb > kLock);
    if (!out.gimbal_lock) a = std::atan2(R(j, i), -s * R(kk, i));
  }
  const Eigen::Matrix3d Rb = axis_matrix(j, b);
  if (!out.gimbal_lock) {
    // The last angle from what is left after the first two: near the singularity a alone is
    // ill-conditioned, and this makes c absorb its error so the rotation stays exact.
    c = angle_about(k, Rb.transpose() * axis_matrix(i, a).transpose() * R);
  } else if (zero_last) {
    a = angle_about(i, R * Rb.transpose());  // R = R_i(a) R_j(b)
  } else {
    c = angle_about(k, Rb.transpose() * R);  // R = R_j(b) R_k(c)
  }
  out.euler.angles = {wrap_angle(a), b, wrap_angle(c)};
  return out;
}

// Nearest rotation of the form R_i(a) R_j(b) (i ≠ j) to R. Such rotations are exactly those
// with R(i, j) = e_iᵀ R e_j = 0. Writing R' = R Eᵀ, the condition is u · (Eᵀ e_j) = 0 with
// u = Rᵀ e_i, and the smallest such E rotates e_j about u × e_j by asin(u · e_j): the distance
// is |asin R(i, j)|. Returns (a, b, distance); a and b are unique, in (−π, π].
Eigen::Vector3d fit_two_axes(int i, int j, const Eigen::Matrix3d& R) {
  const int k = third_axis(i, j);
  const double s = parity(i, j);
  const Eigen::Vector3d u = R.row(i).transpose();
  const Eigen::Vector3d w = Eigen::Vector3d::Unit(j);
  const double d = R(i, j);
  const double residual = std::atan2(std::abs(d), std::hypot(R(i, i), R(i, k)));
  Eigen::Matrix3d Rp = R;
  if (d != 0.0) {
    const Eigen::Vector3d n = u.cross(w);
    const double nn = n.norm();
    // u = ±e_j (residual π/2): every axis perpendicular to e_j is optimal; take e_i.
    const Eigen::Vector3d axis = nn > 0.0 ? Eigen::Vector3d(n / nn) : Eigen::Vector3d::Unit(i);
    Rp = R * Eigen::AngleAxisd(std::copysign(residual, d), axis).toRotationMatrix();
  }
  // R' e_j = R_i(a) e_j = cos a e_j + s sin a e_k.
  const double a = std::atan2(s * Rp(k, j), Rp(j, j));
  const double b = angle_about(j, axis_matrix(i, a).transpose() * Rp);
  return {wrap_angle(a), wrap_angle(b), residual};
}

}  // namespace

Eigen::Vector3d axis_vector(Axis a) { return Eigen::Vector3d::Unit(static_cast<int>(a)); }

EulerSequence EulerSequence::parse(std::string_view text) {
  EulerSequence seq;
  const std::string shown(text);
  if (text.empty() || text.size() > 3) {
    throw InvalidInputError("Euler sequence '" + shown + "': expected 1 to 3 of the letters x, y, z");
  }
  const bool lower = std::islower(static_cast<unsigned char>(text[0])) != 0;
  for (std::size_t n = 0; n < text.size(); ++n) {
    const char ch = text[n];
    const bool is_lower = std::islower(static_cast<unsigned char>(ch)) != 0;
    const char l = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if ((l != 'x' && l != 'y' && l != 'z') || is_lower != lower) {
      throw InvalidInputError("Euler sequence '" + shown +
                              "': expected letters x, y, z all in one case (lower = intrinsic, "
                              "upper = extrinsic)");
    }
    seq.axes_[n] = static_cast<Axis>(l - 'x');
    if (n > 0 && seq.axes_[n] == seq.axes_[n - 1]) {
      throw InvalidInputError("Euler sequence '" + shown + "': consecutive axes must differ");
    }
  }
  seq.size_ = static_cast<int>(text.size());
  seq.intrinsic_ = lower;
  return seq;
}

std::string EulerSequence::str() const {
  std::string s;
  for (int n = 0; n < size_; ++n) {
    const char base = intrinsic_ ? 'x' : 'X';
    s.push_back(static_cast<char>(base + static_cast<int>(axes_[static_cast<std::size_t>(n)])));
  }
  return s;
}

Eigen::Quaterniond to_quaternion(const EulerAngles& e) {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  for (int n = 0; n < e.sequence.size(); ++n) {
    const Eigen::Quaterniond r = axis_rotation(e.sequence.axis(n), e.angles[n]);
    q = e.sequence.intrinsic() ? Eigen::Quaterniond(q * r) : Eigen::Quaterniond(r * q);
  }
  return q.normalized();
}

EulerDecomposition from_quaternion(const EulerSequence& seq, const Eigen::Quaterniond& q) {
  if (seq.size() < 1) throw InvalidInputError("from_quaternion: empty Euler sequence");
  const Eigen::Quaterniond qc = canonicalize(q);  // throws on zero or non-finite q
  const Eigen::Matrix3d R = qc.toRotationMatrix();
  const int i = static_cast<int>(seq.axis(0));
  EulerDecomposition out;
  if (seq.size() == 3) {
    const int j = static_cast<int>(seq.axis(1));
    const int k = static_cast<int>(seq.axis(2));
    if (seq.intrinsic()) {
      out = decompose_intrinsic(i, j, k, R, /*zero_last=*/true);
    } else {
      // Extrinsic (i, j, k) with angles (a, b, c) is R_k(c) R_j(b) R_i(a): intrinsic (k, j, i)
      // with (c, b, a). The last written angle c is the first intrinsic one.
      out = decompose_intrinsic(k, j, i, R, /*zero_last=*/false);
      const Eigen::Vector3d r = out.euler.angles;
      out.euler.angles = {r[2], r[1], r[0]};
    }
  } else if (seq.size() == 2) {
    const int j = static_cast<int>(seq.axis(1));
    if (seq.intrinsic()) {
      const Eigen::Vector3d f = fit_two_axes(i, j, R);  // R ≈ R_i(a) R_j(b)
      out.euler.angles = {f[0], f[1], 0.0};
      out.residual = f[2];
    } else {
      const Eigen::Vector3d f = fit_two_axes(j, i, R);  // R ≈ R_j(b) R_i(a)
      out.euler.angles = {f[1], f[0], 0.0};
      out.residual = f[2];
    }
  } else {
    // A single axis: the nearest rotation about it is the twist of q about that axis, and
    // the distance to it is the angle of the swing.
    const Eigen::Vector3d ax = axis_vector(seq.axis(0));
    const double t = 2.0 * std::atan2(qc.vec().dot(ax), qc.w());
    out.euler.angles = {wrap_angle(t), 0.0, 0.0};
    const Eigen::Quaterniond left = axis_rotation(seq.axis(0), out.euler.angles[0]).inverse() * qc;
    out.residual = 2.0 * std::atan2(left.vec().norm(), std::abs(left.w()));
  }
  out.euler.sequence = seq;
  return out;
}

double wrap_angle(double x) {
  constexpr double kTurn = 2.0 * kPi;
  if (x > kPi || x <= -kPi) {
    // Within three half-turns of 0, one turn off: the subtraction is exact (Sterbenz), as
    // std::remainder's result is.
    x = x >= -3.0 * kPi && x <= 3.0 * kPi ? (x > 0.0 ? x - kTurn : x + kTurn) : std::remainder(x, kTurn);
    if (x <= -kPi) x += kTurn;
  }
  return x;
}

}  // namespace jointlimits::rotation

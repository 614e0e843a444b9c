#pragma once
/// @file
/// Unit quaternions as joint rotations: canonical sign, the paper's (qx, qy, qz) embedding,
/// exponential and logarithm maps, right perturbations and the Jacobians between them.
///
/// Conventions (docs/conventions.md): Hamilton product, active rotations, q_PC maps vectors of
/// the child frame C into the parent frame P (v_P = q_PC * v_C * conj(q_PC)). Tangent increments
/// are right perturbations in the child frame: q ⊗ exp(δ), δ ∈ R³ in radians. In files the
/// component order is (w, x, y, z); Eigen's coeffs() order (x, y, z, w) never leaves this layer.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace jointlimits::rotation {

/// Quaternions whose norm differs from 1 by less than this are treated as unit.
inline constexpr double kUnitTolerance = 1e-9;

/// Returns q / |q| with w ≥ 0. When w == 0 exactly, the sign makes the first non-zero of
/// (x, y, z) positive, so canonicalize(q) == canonicalize(-q) for every q.
/// @throws InvalidInputError if q has a non-finite component or a norm below 1e-12.
[[nodiscard]] Eigen::Quaterniond canonicalize(const Eigen::Quaterniond& q);

/// The paper's embedding: the vector part (qx, qy, qz) of canonicalize(q); a point of the
/// closed unit ball. embed(q) == embed(-q).
[[nodiscard]] Eigen::Vector3d embed(const Eigen::Quaterniond& q);

/// Inverse of embed: w = sqrt(1 - |p|²). Points with |p| > 1 are scaled onto the unit sphere
/// (w = 0). @throws InvalidInputError if p is non-finite or |p| > 1 + 1e-6.
[[nodiscard]] Eigen::Quaterniond unembed(const Eigen::Vector3d& p);

/// Exponential map: the rotation by |phi| radians about phi / |phi|. Exact and smooth at 0.
[[nodiscard]] Eigen::Quaterniond exp(const Eigen::Vector3d& phi);

/// Logarithm map of the canonical representative: a rotation vector with |log(q)| ≤ π.
/// log(exp(phi)) == phi for |phi| < π.
[[nodiscard]] Eigen::Vector3d log(const Eigen::Quaterniond& q);

/// Right perturbation q ⊗ exp(delta) (delta in the child frame, radians).
[[nodiscard]] Eigen::Quaterniond plus(const Eigen::Quaterniond& q, const Eigen::Vector3d& delta);

/// Geodesic angle in [0, π] between the rotations a and b (sign-invariant).
[[nodiscard]] double angular_distance(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

/// J_p_delta: Jacobian of embed(q ⊗ exp(δ)) with respect to δ at δ = 0, for q already canonical
/// (w ≥ 0). Equals ½ (w I + [v]×). A field gradient g = ∂F/∂p becomes the tangent gradient
/// J_p_deltaᵀ g.
[[nodiscard]] Eigen::Matrix3d embed_jacobian(const Eigen::Quaterniond& q_canonical);

/// Converts (w, x, y, z) as stored in files to an Eigen quaternion (Eigen's constructor takes
/// the same order; this name exists so the order is visible at every I/O boundary).
[[nodiscard]] inline Eigen::Quaterniond from_wxyz(double w, double x, double y, double z) {
  return Eigen::Quaterniond(w, x, y, z);
}

/// (w, x, y, z) for writing to files.
[[nodiscard]] inline Eigen::Vector4d to_wxyz(const Eigen::Quaterniond& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

}  // namespace jointlimits::rotation

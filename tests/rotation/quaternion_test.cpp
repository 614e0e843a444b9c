// Tests of rotation/quaternion.hpp and of the shared finite-difference helpers in
// testing/numerical.hpp.

#include "jointlimits/rotation/quaternion.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "../../src/rotation/canonicalize_inline.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/testing/numerical.hpp"

namespace {

namespace rot = jointlimits::rotation;
namespace jt = jointlimits::testing;
using jointlimits::InvalidInputError;

constexpr double kPi = std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Rotation-matrix distance: independent of the quaternion sign and of angular_distance.
double rotation_gap(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return (a.normalized().toRotationMatrix() - b.normalized().toRotationMatrix()).norm();
}

Eigen::Quaterniond aa(double angle, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

// Hostile fixtures for the sign convention, as (w, x, y, z); some are not unit.
std::vector<Eigen::Quaterniond> hostile_quaternions() {
  const Eigen::Vector3d g = Eigen::Vector3d(1.0, -2.0, 3.0).normalized();
  const double tiny = 1e-12;
  const double rest = std::sqrt(1.0 - tiny * tiny);
  return {
      Eigen::Quaterniond::Identity(),
      Eigen::Quaterniond(-1.0, 0.0, 0.0, 0.0),
      Eigen::Quaterniond(tiny, rest * g.x(), rest * g.y(), rest * g.z()),
      Eigen::Quaterniond(-tiny, rest * g.x(), rest * g.y(), rest * g.z()),
      aa(1e-5, g),
      aa(-1e-5, Eigen::Vector3d::UnitY()),
      // Exactly π: w == 0 exactly.
      Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0),
      Eigen::Quaterniond(0.0, 0.0, 1.0, 0.0),
      Eigen::Quaterniond(0.0, 0.0, 0.0, 1.0),
      Eigen::Quaterniond(0.0, -1.0, 0.0, 0.0),
      Eigen::Quaterniond(0.0, 0.0, -1.0, 0.0),
      Eigen::Quaterniond(0.0, 0.0, 0.0, -1.0),
      Eigen::Quaterniond(0.0, g.x(), g.y(), g.z()),
      Eigen::Quaterniond(0.0, -g.x(), -g.y(), -g.z()),
      Eigen::Quaterniond(0.0, 0.0, -0.6, 0.8),
      Eigen::Quaterniond(-0.0, -0.0, -0.6, 0.8),
      // π about the axes through Eigen (w = cos(π/2) ≈ 6e-17, not 0).
      aa(kPi, Eigen::Vector3d::UnitX()),
      aa(kPi, Eigen::Vector3d::UnitY()),
      aa(kPi, Eigen::Vector3d::UnitZ()),
      aa(kPi, g),
      // Not unit.
      Eigen::Quaterniond(-3.0, 1.0, 2.0, -0.5),
      Eigen::Quaterniond(0.0, 0.0, -7.0, 0.0),
      Eigen::Quaterniond(1e-11, 0.0, 0.0, 0.0),
  };
}

// ------------------------------------------------------------------------------------------
// canonicalize

TEST(QuaternionCanonicalize, HostileFixturesAreUnitNonNegativeAndSignInvariant) {
  for (const Eigen::Quaterniond& q : hostile_quaternions()) {
    SCOPED_TRACE(testing::Message() << "q = (" << q.w() << ", " << q.x() << ", " << q.y()
                                    << ", " << q.z() << ")");
    const Eigen::Quaterniond c = rot::canonicalize(q);
    const Eigen::Quaterniond n(-q.coeffs());
    const Eigen::Quaterniond cn = rot::canonicalize(n);
    EXPECT_GE(c.w(), 0.0);
    EXPECT_FALSE(std::signbit(c.w())) << "w must be +0, not -0";
    EXPECT_NEAR(c.norm(), 1.0, 1e-15);
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(c.coeffs()[i], cn.coeffs()[i]) << "component " << i;
      EXPECT_EQ(std::signbit(c.coeffs()[i]), std::signbit(cn.coeffs()[i])) << "component " << i;
    }
    EXPECT_LT(rotation_gap(c, q), 1e-15);
    if (c.w() == 0.0) {
      // The first non-zero of (x, y, z) is positive.
      for (int i = 0; i < 3; ++i) {
        if (c.vec()[i] != 0.0) {
          EXPECT_GT(c.vec()[i], 0.0);
          break;
        }
      }
    }
    // Idempotent (renormalising a unit quaternion may move the last bit).
    EXPECT_LT((rot::canonicalize(c).coeffs() - c.coeffs()).norm(), 4e-16);
  }
}

// The library's hot paths call detail::canonicalize_inline, which answers the common case itself
// and hands the rest to detail::canonicalize_general: the two must agree bit for bit wherever the
// inline path answers, and the public canonicalize() with them (w = 0, tiny, huge, random).
TEST(QuaternionCanonicalize, InlinePathGivesTheGeneralPathsBits) {
  std::vector<Eigen::Quaterniond> qs = hostile_quaternions();
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> e(-30.0, 30.0);
  for (int i = 0; i < 2000; ++i) {
    const double s = std::pow(10.0, e(rng));  // norms from 1e-30 to 1e30
    qs.emplace_back(s * g(rng), s * g(rng), s * g(rng), s * g(rng));
  }
  qs.emplace_back(0.0, -1e-7, 2e-7, 0.0);   // w = 0, first non-zero negative
  qs.emplace_back(-0.0, 0.0, 0.0, -3.0);  // w = −0
  qs.emplace_back(1e-320, 1.0, 0.0, 0.0);   // w underflows to 0 when normalised
  for (const Eigen::Quaterniond& q : qs) {
    const double n2 = q.coeffs().squaredNorm();
    if (!q.coeffs().allFinite() || !(n2 >= 1e-24)) continue;  // the errors (ThrowsOnZeroOrNonFinite)
    const Eigen::Quaterniond a = rot::detail::canonicalize_inline(q);
    const Eigen::Quaterniond b = rot::detail::canonicalize_general(q);
    const Eigen::Quaterniond c = rot::canonicalize(q);
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(c.coeffs()[k], b.coeffs()[k]) << "component " << k;
      EXPECT_EQ(a.coeffs()[k], b.coeffs()[k]) << "component " << k << " of (" << q.w() << ", " << q.x() << ", " << q.y() << ", " << q.z() << ")";
      EXPECT_EQ(std::signbit(a.coeffs()[k]), std::signbit(b.coeffs()[k])) << "component " << k;
    }
  }
}

TEST(QuaternionCanonicalize, SpecificValues) {
  EXPECT_EQ(rot::to_wxyz(rot::canonicalize(Eigen::Quaterniond(-1, 0, 0, 0))),
            Eigen::Vector4d(1, 0, 0, 0));
  EXPECT_EQ(rot::to_wxyz(rot::canonicalize(Eigen::Quaterniond(0, 0, -7, 0))),
            Eigen::Vector4d(0, 0, 1, 0));
  EXPECT_EQ(rot::to_wxyz(rot::canonicalize(Eigen::Quaterniond(0, 0, -0.6, 0.8))),
            Eigen::Vector4d(0, 0, 0.6, -0.8));
  EXPECT_EQ(rot::to_wxyz(rot::canonicalize(Eigen::Quaterniond(-2, 0, 0, 0))),
            Eigen::Vector4d(1, 0, 0, 0));
  const Eigen::Vector4d c = rot::to_wxyz(rot::canonicalize(Eigen::Quaterniond(-3, 1, 2, -0.5)));
  const double n = std::sqrt(9.0 + 1.0 + 4.0 + 0.25);
  EXPECT_NEAR(c[0], 3.0 / n, 1e-16);
  EXPECT_NEAR(c[1], -1.0 / n, 1e-16);
  EXPECT_NEAR(c[2], -2.0 / n, 1e-16);
  EXPECT_NEAR(c[3], 0.5 / n, 1e-16);
}

TEST(QuaternionCanonicalize, HugeFiniteComponentsDoNotOverflow) {
  // Regression: c.norm() overflowed to inf, which silently returned the zero quaternion.
  const Eigen::Quaterniond c = rot::canonicalize(Eigen::Quaterniond(-1e300, 1e300, 0, 0));
  EXPECT_NEAR(c.w(), std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(c.x(), -std::sqrt(0.5), 1e-15);
}

TEST(QuaternionCanonicalize, ThrowsOnZeroOrNonFinite) {
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(0, 0, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(1e-13, 0, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(kNaN, 0, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(1, kNaN, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(1, 0, kInf, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::canonicalize(Eigen::Quaterniond(1, 0, 0, -kInf)), InvalidInputError);
  EXPECT_THROW((void)rot::embed(Eigen::Quaterniond(0, 0, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::log(Eigen::Quaterniond(0, kNaN, 0, 0)), InvalidInputError);
}

// ------------------------------------------------------------------------------------------
// embed / unembed

TEST(QuaternionEmbed, RoundTripOnSeededRotations) {
  std::mt19937_64 rng(20240601);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(rng);
    const Eigen::Vector3d p = rot::embed(q);
    EXPECT_LE(p.norm(), 1.0 + 1e-15);
    EXPECT_EQ(p, rot::embed(Eigen::Quaterniond(-q.coeffs())));
    const Eigen::Quaterniond c = rot::canonicalize(q);
    const Eigen::Quaterniond u = rot::unembed(p);
    EXPECT_EQ(u.vec(), p);
    // w = sqrt(1 − |p|²) loses digits as w → 0: absolute error ≈ eps / w.
    EXPECT_NEAR(u.w(), c.w(), 1e-15 + 1e-15 / std::max(c.w(), 1e-6));
    EXPECT_NEAR(u.norm(), 1.0, 1e-15);
    EXPECT_LT((rot::embed(u) - p).norm(), 4e-16);
  }
}

TEST(QuaternionEmbed, HostileFixturesAreSignInvariant) {
  for (const Eigen::Quaterniond& q : hostile_quaternions()) {
    EXPECT_EQ(rot::embed(q), rot::embed(Eigen::Quaterniond(-q.coeffs())));
    EXPECT_LE(rot::embed(q).norm(), 1.0 + 1e-15);
  }
  EXPECT_EQ(rot::embed(Eigen::Quaterniond::Identity()), Eigen::Vector3d::Zero());
  EXPECT_EQ(rot::embed(Eigen::Quaterniond(0, 0, -1, 0)), Eigen::Vector3d(0, 1, 0));
  EXPECT_LT((rot::embed(Eigen::Quaterniond(-2, 0, 0, 2)) - Eigen::Vector3d(0, 0, -std::sqrt(0.5)))
                .norm(),
            2e-16);
}

TEST(QuaternionUnembed, InsideTheBall) {
  const Eigen::Quaterniond q = rot::unembed(Eigen::Vector3d(0.6, 0.0, 0.0));
  EXPECT_DOUBLE_EQ(q.w(), 0.8);
  EXPECT_EQ(q.x(), 0.6);
  EXPECT_EQ(rot::to_wxyz(rot::unembed(Eigen::Vector3d::Zero())), Eigen::Vector4d(1, 0, 0, 0));
}

TEST(QuaternionUnembed, SlightlyOutsideIsScaledOntoTheSphere) {
  const Eigen::Vector3d dir = Eigen::Vector3d(2.0, -1.0, 0.5).normalized();
  for (double excess : {0.0, 1e-12, 1e-9, 5e-7, 9.9e-7}) {
    SCOPED_TRACE(excess);
    const Eigen::Quaterniond q = rot::unembed((1.0 + excess) * dir);
    EXPECT_EQ(q.w(), 0.0);
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
    EXPECT_LT((q.vec() - dir).norm(), 1e-15);
  }
}

TEST(QuaternionUnembed, ThrowsBeyondTolerance) {
  const Eigen::Vector3d dir = Eigen::Vector3d(2.0, -1.0, 0.5).normalized();
  EXPECT_THROW((void)rot::unembed((1.0 + 2e-6) * dir), InvalidInputError);
  EXPECT_THROW((void)rot::unembed(Eigen::Vector3d(1.5, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::unembed(Eigen::Vector3d(kNaN, 0, 0)), InvalidInputError);
  EXPECT_THROW((void)rot::unembed(Eigen::Vector3d(0, kInf, 0)), InvalidInputError);
}

// ------------------------------------------------------------------------------------------
// exp / log / plus

TEST(QuaternionExpLog, RoundTripOnSeededSweep) {
  std::mt19937_64 rng(7);
  for (int n = 0; n < 2000; ++n) {
    const double angle = jt::uniform(rng, 0.0, kPi - 1e-9);
    const Eigen::Vector3d phi = angle * jt::random_unit_vector(rng);
    const Eigen::Quaterniond q = rot::exp(phi);
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
    EXPECT_GE(q.w(), 0.0);
    EXPECT_LT(rotation_gap(q, Eigen::Quaterniond(Eigen::AngleAxisd(angle, phi.normalized()))),
              1e-14);
    const Eigen::Vector3d back = rot::log(q);
    EXPECT_LT((back - phi).norm(), 1e-14 * (1.0 + angle)) << "angle " << angle;
  }
}

TEST(QuaternionExpLog, SmallAnglesAreAccurate) {
  const Eigen::Vector3d u = Eigen::Vector3d(0.3, -0.4, 1.2).normalized();
  for (double angle : {1e-16, 1e-12, 1e-8, 1e-5, 1e-4, 1.0001e-4, 1e-3}) {
    SCOPED_TRACE(angle);
    const Eigen::Vector3d phi = angle * u;
    const Eigen::Quaterniond q = rot::exp(phi);
    EXPECT_NEAR(q.w(), std::cos(0.5 * angle), 1e-16);
    EXPECT_LT((q.vec() - std::sin(0.5 * angle) * u).norm(), 1e-16 * angle);
    EXPECT_LT((rot::log(q) - phi).norm(), 1e-15 * angle);
  }
  EXPECT_EQ(rot::to_wxyz(rot::exp(Eigen::Vector3d::Zero())), Eigen::Vector4d(1, 0, 0, 0));
  EXPECT_EQ(rot::log(Eigen::Quaterniond::Identity()), Eigen::Vector3d::Zero());
  EXPECT_EQ(rot::log(Eigen::Quaterniond(-1, 0, 0, 0)), Eigen::Vector3d::Zero());
  // A rotation of 2e-11 rad written directly (takes the |v| < 1e-10 branch of log).
  const Eigen::Quaterniond t(std::cos(1e-11), std::sin(1e-11), 0, 0);
  EXPECT_NEAR(rot::log(t).x(), 2e-11, 1e-26);
}

TEST(QuaternionExpLog, LogNormIsAtMostPi) {
  std::mt19937_64 rng(11);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(rng);  // both hemispheres
    const Eigen::Vector3d phi = rot::log(q);
    EXPECT_LE(phi.norm(), kPi + 1e-15);
    EXPECT_LT(rotation_gap(rot::exp(phi), q), 1e-14);
    EXPECT_EQ(rot::log(Eigen::Quaterniond(-q.coeffs())), phi);
  }
}

TEST(QuaternionExpLog, LogAtExactlyPi) {
  EXPECT_EQ(rot::log(Eigen::Quaterniond(0, 1, 0, 0)), Eigen::Vector3d(kPi, 0, 0));
  EXPECT_EQ(rot::log(Eigen::Quaterniond(0, 0, -1, 0)), Eigen::Vector3d(0, kPi, 0));
  EXPECT_EQ(rot::log(Eigen::Quaterniond(0, 0, 0, 1)), Eigen::Vector3d(0, 0, kPi));
  const Eigen::Vector3d g = Eigen::Vector3d(-1.0, 2.0, 2.0) / 3.0;
  const Eigen::Vector3d phi = rot::log(Eigen::Quaterniond(0, g.x(), g.y(), g.z()));
  EXPECT_NEAR(phi.norm(), kPi, 1e-15);
  EXPECT_LT((phi + kPi * g).norm(), 1e-15);  // first non-zero component made positive
  // Through exp: the angle π is kept (cos(π/2) > 0 in floating point).
  const Eigen::Vector3d back = rot::log(rot::exp(kPi * g));
  EXPECT_NEAR(back.norm(), kPi, 1e-15);
  EXPECT_LT(rotation_gap(rot::exp(back), rot::exp(kPi * g)), 1e-15);
}

TEST(QuaternionPlus, IsRightPerturbation) {
  std::mt19937_64 rng(3);
  for (int n = 0; n < 200; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(rng);
    const Eigen::Vector3d d = jt::uniform(rng, 0.0, 2.0) * jt::random_unit_vector(rng);
    const Eigen::Quaterniond p = rot::plus(q, d);
    EXPECT_NEAR(p.norm(), 1.0, 1e-15);
    // Right perturbation: the child-frame axis d is rotated into the parent frame by q.
    const Eigen::Matrix3d expected =
        q.toRotationMatrix() * Eigen::AngleAxisd(d.norm(), d.normalized()).toRotationMatrix();
    EXPECT_LT((p.toRotationMatrix() - expected).norm(), 1e-14);
    EXPECT_LT(rotation_gap(rot::plus(p, -d), q), 1e-14);
  }
}

// ------------------------------------------------------------------------------------------
// embed_jacobian

TEST(QuaternionEmbedJacobian, ClosedFormAtAKnownPoint) {
  const Eigen::Quaterniond q = rot::canonicalize(Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5));
  Eigen::Matrix3d expected;
  // ½ (w I + [v]×) with w = 0.5, v = (0.5, −0.5, 0.5).
  expected << 0.25, -0.25, -0.25,  //
      0.25, 0.25, -0.25,           //
      0.25, 0.25, 0.25;
  EXPECT_LT((rot::embed_jacobian(q) - expected).norm(), 1e-16);
  EXPECT_EQ(rot::embed_jacobian(Eigen::Quaterniond::Identity()),
            Eigen::Matrix3d(0.5 * Eigen::Matrix3d::Identity()));
}

TEST(QuaternionEmbedJacobian, MatchesNumericalDifferentiation) {
  std::mt19937_64 rng(99);
  int checked = 0;
  for (int n = 0; n < 500; ++n) {
    const Eigen::Quaterniond q = rot::canonicalize(jt::random_rotation(rng));
    // embed is discontinuous on w = 0, so keep the finite-difference steps away from it.
    if (q.w() < 1e-3) continue;
    const auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
      return rot::embed(rot::plus(q, Eigen::Vector3d(d)));
    };
    const Eigen::MatrixXd num = jt::numerical_jacobian(f, Eigen::VectorXd::Zero(3));
    ASSERT_EQ(num.rows(), 3);
    ASSERT_EQ(num.cols(), 3);
    EXPECT_LT((num - rot::embed_jacobian(q)).cwiseAbs().maxCoeff(), 1e-7);
    ++checked;
  }
  EXPECT_GT(checked, 450);
}

// ------------------------------------------------------------------------------------------
// angular_distance

TEST(QuaternionAngularDistance, KnownAngles) {
  // Regression: the formula returned half the angle (2 atan2 instead of 4 atan2).
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  EXPECT_NEAR(rot::angular_distance(id, aa(0.5, Eigen::Vector3d::UnitX())), 0.5, 1e-15);
  EXPECT_NEAR(rot::angular_distance(id, Eigen::Quaterniond(0, 1, 0, 0)), kPi, 1e-15);
  EXPECT_NEAR(rot::angular_distance(aa(0.3, Eigen::Vector3d::UnitZ()),
                                    aa(-0.4, Eigen::Vector3d::UnitZ())),
              0.7, 1e-15);
  EXPECT_NEAR(rot::angular_distance(aa(3.0, Eigen::Vector3d::UnitZ()),
                                    aa(-3.0, Eigen::Vector3d::UnitZ())),
              2.0 * kPi - 6.0, 1e-14);
  EXPECT_EQ(rot::angular_distance(id, id), 0.0);
  EXPECT_EQ(rot::angular_distance(id, Eigen::Quaterniond(-1, 0, 0, 0)), 0.0);
}

TEST(QuaternionAngularDistance, EqualsAngleOfExpOnSeededSweep) {
  std::mt19937_64 rng(5);
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  for (int n = 0; n < 2000; ++n) {
    const double angle = jt::uniform(rng, 0.0, kPi);
    const Eigen::Vector3d phi = angle * jt::random_unit_vector(rng);
    const Eigen::Quaterniond e = rot::exp(phi);
    EXPECT_NEAR(rot::angular_distance(id, e), angle, 1e-14);
    // Bi-invariant: the distance between q and q ⊗ exp(phi) (or exp(phi) ⊗ q) is |phi|.
    const Eigen::Quaterniond q = jt::random_rotation(rng);
    const Eigen::Quaterniond right(q * e);
    const Eigen::Quaterniond left(e * q);
    EXPECT_NEAR(rot::angular_distance(q, right), angle, 1e-13);
    EXPECT_NEAR(rot::angular_distance(q, left), angle, 1e-13);
    // Symmetric and sign-invariant.
    EXPECT_EQ(rot::angular_distance(q, right), rot::angular_distance(right, q));
    EXPECT_EQ(rot::angular_distance(q, right),
              rot::angular_distance(Eigen::Quaterniond(-q.coeffs()), right));
    EXPECT_EQ(rot::angular_distance(q, right),
              rot::angular_distance(q, Eigen::Quaterniond(-right.coeffs())));
    const double d = rot::angular_distance(q, jt::random_rotation(rng));
    EXPECT_GE(d, 0.0);
    EXPECT_LE(d, kPi);
  }
}

TEST(QuaternionAngularDistance, TinyAnglesAreAccurate) {
  const Eigen::Vector3d u = Eigen::Vector3d(1.0, 2.0, -2.0) / 3.0;
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  for (double angle : {1e-15, 1e-12, 1e-9, 1e-6}) {
    SCOPED_TRACE(angle);
    // Relative accuracy against the identity (acos(|a·b|) would give 0 below ~1e-8).
    EXPECT_NEAR(rot::angular_distance(id, rot::exp(angle * u)), angle, 1e-14 * angle);
    // Around a generic rotation the components carry rounding of ~1e-16 absolute.
    const Eigen::Quaterniond q = aa(2.0, Eigen::Vector3d(0.2, 0.9, -0.4));
    EXPECT_NEAR(rot::angular_distance(q, rot::plus(q, angle * u)), angle, 1e-15);
  }
}

// ------------------------------------------------------------------------------------------
// testing/numerical.hpp

TEST(NumericalGradient, QuadraticIsExact) {
  Eigen::Matrix3d A;
  A << 4.0, 1.0, -0.5,  //
      1.0, 3.0, 0.25,   //
      -0.5, 0.25, 2.0;
  const Eigen::Vector3d b(1.0, -2.0, 0.5);
  const auto f = [&](const Eigen::VectorXd& xd) {
    const Eigen::Vector3d x = xd;
    return 0.5 * x.dot(A * x) + b.dot(x) + 7.0;
  };
  for (const Eigen::Vector3d& x0 : {Eigen::Vector3d(0.1, -0.2, 0.3),
                                    Eigen::Vector3d(0.0, 0.0, 0.0),
                                    Eigen::Vector3d(250.0, -1000.0, 3.0)}) {
    const Eigen::VectorXd x = x0;
    const Eigen::VectorXd g = jt::numerical_gradient(f, x);
    const Eigen::Vector3d expected = A * x0 + b;
    ASSERT_EQ(g.size(), 3);
    // Central differences are exact for quadratics up to rounding, eps |f| / h.
    const double scale = 1.0 + std::abs(f(x));
    EXPECT_LT((g - expected).norm(), 1e-10 * scale) << g.transpose();
  }
}

TEST(NumericalGradient, IsCentralAndScaled) {
  // f = x³ at x = 1: central error h² ≈ 3.7e-11, a forward difference would be off by 3h.
  const auto cube = [](const Eigen::VectorXd& x) { return x[0] * x[0] * x[0]; };
  const Eigen::VectorXd one = Eigen::VectorXd::Constant(1, 1.0);
  EXPECT_NEAR(jt::numerical_gradient(cube, one)[0], 3.0, 1e-9);
  // An explicit step: error exactly h² (up to rounding) for the cube.
  EXPECT_NEAR(jt::numerical_gradient(cube, one, 1e-3)[0], 3.0 + 1e-6, 1e-12);
  // Scaled step at |x| = 1e4: relative accuracy is kept.
  const auto sine = [](const Eigen::VectorXd& x) { return std::sin(1e-4 * x[0]); };
  const Eigen::VectorXd big = Eigen::VectorXd::Constant(1, 1e4);
  EXPECT_NEAR(jt::numerical_gradient(sine, big)[0], 1e-4 * std::cos(1.0), 1e-13);
  EXPECT_NEAR(jt::default_step(), 6.0554544523933395e-06, 1e-20);
}

TEST(NumericalJacobian, MatchesAnalyticNonSquare) {
  const auto f = [](const Eigen::VectorXd& x) {
    Eigen::VectorXd y(2);
    y << std::sin(x[0]) * x[1], x[0] * x[0] + std::exp(x[1]) - 3.0 * x[2];
    return y;
  };
  const Eigen::VectorXd x = Eigen::Vector3d(0.7, -0.3, 2.0);
  Eigen::MatrixXd expected(2, 3);
  expected << std::cos(0.7) * -0.3, std::sin(0.7), 0.0,  //
      1.4, std::exp(-0.3), -3.0;
  const Eigen::MatrixXd J = jt::numerical_jacobian(f, x);
  ASSERT_EQ(J.rows(), 2);
  ASSERT_EQ(J.cols(), 3);
  EXPECT_LT((J - expected).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(NumericalTangentGradient, RotatedVectorProjection) {
  // f(q) = c · (R(q) v). With R(q ⊗ exp δ) v ≈ R (v + δ × v):
  // f ≈ f(q) + (Rᵀc) · (δ × v) = f(q) + δ · (v × Rᵀc), so the gradient is v × (Rᵀ c).
  std::mt19937_64 rng(17);
  for (int n = 0; n < 200; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(rng);
    const Eigen::Vector3d c(jt::uniform(rng, -2, 2), jt::uniform(rng, -2, 2),
                            jt::uniform(rng, -2, 2));
    const Eigen::Vector3d v(jt::uniform(rng, -2, 2), jt::uniform(rng, -2, 2),
                            jt::uniform(rng, -2, 2));
    const auto f = [&](const Eigen::Quaterniond& r) { return c.dot(r * v); };
    const Eigen::Vector3d expected = v.cross(q.toRotationMatrix().transpose() * c);
    const Eigen::Vector3d g = jt::numerical_tangent_gradient(f, q);
    EXPECT_LT((g - expected).norm(), 1e-9 * (1.0 + expected.norm()));
  }
}

TEST(NumericalTangentGradient, MatchesEmbedJacobianTransposed) {
  std::mt19937_64 rng(23);
  for (int n = 0; n < 200; ++n) {
    const Eigen::Quaterniond q = rot::canonicalize(jt::random_rotation(rng));
    if (q.w() < 1e-3) continue;
    const Eigen::Vector3d g(jt::uniform(rng, -1, 1), jt::uniform(rng, -1, 1),
                            jt::uniform(rng, -1, 1));
    const auto f = [&](const Eigen::Quaterniond& r) { return g.dot(rot::embed(r)); };
    const Eigen::Vector3d expected = rot::embed_jacobian(q).transpose() * g;
    EXPECT_LT((jt::numerical_tangent_gradient(f, q) - expected).norm(), 1e-9);
  }
}

TEST(NumericalRandom, RawEngineIsTheStandardOne) {
  // The C++ standard fixes the 10000th output of a default-constructed mt19937_64.
  std::mt19937_64 rng;
  rng.discard(9999);
  EXPECT_EQ(rng(), 9981545732273789042ULL);
}

TEST(NumericalRandom, UniformIsDeterministicAndInRange) {
  std::mt19937_64 a(42);
  std::mt19937_64 b(42);
  std::mt19937_64 raw(42);
  for (int n = 0; n < 1000; ++n) {
    const double u = jt::uniform01(a);
    EXPECT_EQ(u, static_cast<double>(raw() >> 11) * 0x1.0p-53);
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
    const double v = jt::uniform(b, -3.0, 5.0);
    EXPECT_EQ(v, -3.0 + 8.0 * u);
    EXPECT_GE(v, -3.0);
    EXPECT_LT(v, 5.0);
  }
}

TEST(NumericalRandom, RotationsAreUnitDeterministicAndHaarDistributed) {
  std::mt19937_64 a(1234);
  std::mt19937_64 b(1234);
  const int count = 40000;
  Eigen::Vector4d mean_sq = Eigen::Vector4d::Zero();
  double mean_abs_w = 0.0;
  int below_half_pi = 0;
  int negative_w = 0;
  for (int n = 0; n < count; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(a);
    EXPECT_EQ(q.coeffs(), jt::random_rotation(b).coeffs());
    EXPECT_NEAR(q.norm(), 1.0, 1e-15);
    mean_sq += q.coeffs().cwiseAbs2();
    mean_abs_w += std::abs(q.w());
    if (2.0 * std::acos(std::min(1.0, std::abs(q.w()))) < 0.5 * kPi) ++below_half_pi;
    if (q.w() < 0.0) ++negative_w;
  }
  mean_sq /= count;
  mean_abs_w /= count;
  // Uniform on S³: E[q_i²] = 1/4 (sd of the mean 0.25/√N ≈ 0.0013), E|w| = 4/(3π).
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mean_sq[i], 0.25, 0.008) << i;
  EXPECT_NEAR(mean_abs_w, 4.0 / (3.0 * kPi), 0.008);
  // Haar: P(angle < t) = (t − sin t) / π.
  EXPECT_NEAR(static_cast<double>(below_half_pi) / count, (0.5 * kPi - 1.0) / kPi, 0.008);
  EXPECT_NEAR(static_cast<double>(negative_w) / count, 0.5, 0.015);
  std::mt19937_64 c(1234);
  const Eigen::Vector3d u = jt::random_unit_vector(c);
  EXPECT_NEAR(u.norm(), 1.0, 1e-15);
}

}  // namespace

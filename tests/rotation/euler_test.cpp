// Tests of rotation/euler.hpp.

#include "jointlimits/rotation/euler.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/testing/numerical.hpp"

namespace {

namespace rot = jointlimits::rotation;
namespace jt = jointlimits::testing;
using jointlimits::InvalidInputError;
using rot::Axis;
using rot::EulerSequence;

constexpr double kPi = std::numbers::pi;

double rotation_gap(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return (a.normalized().toRotationMatrix() - b.normalized().toRotationMatrix()).norm();
}

// Angle difference modulo 2π, in [0, π].
double angle_gap(double a, double b) { return std::abs(std::remainder(a - b, 2.0 * kPi)); }

Eigen::Quaterniond R(char axis, double angle) {
  const Eigen::Vector3d v = axis == 'x'   ? Eigen::Vector3d::UnitX()
                            : axis == 'y' ? Eigen::Vector3d::UnitY()
                                          : Eigen::Vector3d::UnitZ();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, v));
}

rot::EulerAngles euler(const std::string& seq, double a1, double a2 = 0.0, double a3 = 0.0) {
  rot::EulerAngles e;
  e.sequence = EulerSequence::parse(seq);
  e.angles = {a1, a2, a3};
  return e;
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(c - 'a' + 'A');
  return s;
}

const std::vector<std::string> kTaitBryan = {"xyz", "xzy", "yxz", "yzx", "zxy", "zyx"};
const std::vector<std::string> kProper = {"xyx", "xzx", "yxy", "yzy", "zxz", "zyz"};
const std::vector<std::string> kTwoAxis = {"xy", "xz", "yx", "yz", "zx", "zy"};

// ------------------------------------------------------------------------------------------
// EulerSequence

TEST(EulerSequence, ParsesExamples) {
  const EulerSequence x = EulerSequence::parse("x");
  EXPECT_EQ(x.size(), 1);
  EXPECT_EQ(x.axis(0), Axis::X);
  EXPECT_TRUE(x.intrinsic());

  const EulerSequence zy = EulerSequence::parse("zy");
  EXPECT_EQ(zy.size(), 2);
  EXPECT_EQ(zy.axis(0), Axis::Z);
  EXPECT_EQ(zy.axis(1), Axis::Y);
  EXPECT_TRUE(zy.intrinsic());

  const EulerSequence zyx = EulerSequence::parse("zyx");
  EXPECT_EQ(zyx.size(), 3);
  EXPECT_EQ(zyx.axis(0), Axis::Z);
  EXPECT_EQ(zyx.axis(1), Axis::Y);
  EXPECT_EQ(zyx.axis(2), Axis::X);
  EXPECT_TRUE(zyx.intrinsic());

  const EulerSequence ZXZ = EulerSequence::parse("ZXZ");
  EXPECT_EQ(ZXZ.size(), 3);
  EXPECT_EQ(ZXZ.axis(0), Axis::Z);
  EXPECT_EQ(ZXZ.axis(1), Axis::X);
  EXPECT_EQ(ZXZ.axis(2), Axis::Z);
  EXPECT_FALSE(ZXZ.intrinsic());

  EXPECT_NE(EulerSequence::parse("zyx"), EulerSequence::parse("ZYX"));
  EXPECT_EQ(EulerSequence::parse("zyx"), EulerSequence::parse("zyx"));
}

TEST(EulerSequence, RejectsInvalidText) {
  for (const char* text : {"", "xx", "zyxz", "Xy", "a", "xYz", "zyy", "x y", "xyzx", "1",
                           "w", "XX", "xyX"}) {
    SCOPED_TRACE(text);
    try {
      (void)EulerSequence::parse(text);
      ADD_FAILURE() << "accepted '" << text << "'";
    } catch (const InvalidInputError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + std::string(text) + "'"), std::string::npos)
          << e.what();
    }
  }
}

TEST(EulerSequence, AllSequencesParseAndRoundTripThroughStr) {
  int accepted = 0;
  const std::string letters = "xyz";
  std::vector<std::string> all;
  for (char a : letters) {
    all.emplace_back(1, a);
    for (char b : letters) {
      all.push_back(std::string{a, b});
      for (char c : letters) all.push_back(std::string{a, b, c});
    }
  }
  for (const std::string& lower : all) {
    for (const std::string& text : {lower, upper(lower)}) {
      bool valid = true;
      for (std::size_t n = 1; n < text.size(); ++n) valid = valid && text[n] != text[n - 1];
      if (!valid) {
        EXPECT_THROW((void)EulerSequence::parse(text), InvalidInputError) << text;
        continue;
      }
      const EulerSequence seq = EulerSequence::parse(text);
      EXPECT_EQ(seq.str(), text);
      EXPECT_EQ(EulerSequence::parse(seq.str()), seq);
      EXPECT_EQ(seq.intrinsic(), text == lower);
      ++accepted;
    }
  }
  // 3 + 6 + 12 per case.
  EXPECT_EQ(accepted, 42);
}

TEST(EulerSequence, AxisVectors) {
  EXPECT_EQ(rot::axis_vector(Axis::X), Eigen::Vector3d::UnitX());
  EXPECT_EQ(rot::axis_vector(Axis::Y), Eigen::Vector3d::UnitY());
  EXPECT_EQ(rot::axis_vector(Axis::Z), Eigen::Vector3d::UnitZ());
}

// ------------------------------------------------------------------------------------------
// to_quaternion

TEST(EulerToQuaternion, IntrinsicAndExtrinsicOrder) {
  const double a1 = 0.7;
  const double a2 = -0.4;
  const double a3 = 1.9;
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("zy", a1, a2)), R('z', a1) * R('y', a2)),
            1e-15);
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("ZY", a1, a2)), R('y', a2) * R('z', a1)),
            1e-15);
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("zyx", a1, a2, a3)),
                         R('z', a1) * R('y', a2) * R('x', a3)),
            1e-15);
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("XYZ", a1, a2, a3)),
                         R('z', a3) * R('y', a2) * R('x', a1)),
            1e-15);
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("x", a1)), R('x', a1)), 1e-15);
  // Only seq.size() angles are used.
  EXPECT_LT(rotation_gap(rot::to_quaternion(euler("zy", a1, a2, 5.0)), R('z', a1) * R('y', a2)),
            1e-15);
  EXPECT_NEAR(rot::to_quaternion(euler("zyx", a1, a2, a3)).norm(), 1.0, 1e-15);
}

TEST(EulerToQuaternion, QuarterTurnsByHand) {
  // Rz(90°) Ry(90°) e_x: Ry takes e_x to −e_z, Rz keeps it.
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d intr = rot::to_quaternion(euler("zy", kPi / 2, kPi / 2)) * ex;
  EXPECT_LT((intr - Eigen::Vector3d(0, 0, -1)).norm(), 1e-15);
  // Ry(90°) Rz(90°) e_x: Rz takes e_x to e_y, Ry keeps it.
  const Eigen::Vector3d extr = rot::to_quaternion(euler("ZY", kPi / 2, kPi / 2)) * ex;
  EXPECT_LT((extr - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
}

// ------------------------------------------------------------------------------------------
// from_quaternion, three axes

struct ThreeAxisCase {
  std::string seq;
  bool proper;
};

std::vector<ThreeAxisCase> three_axis_cases() {
  std::vector<ThreeAxisCase> out;
  for (const std::string& s : kTaitBryan) {
    out.push_back({s, false});
    out.push_back({upper(s), false});
  }
  for (const std::string& s : kProper) {
    out.push_back({s, true});
    out.push_back({upper(s), true});
  }
  return out;
}

TEST(EulerFromQuaternion, ThreeAxisRoundTripOnSeededSweep) {
  const auto cases = three_axis_cases();
  ASSERT_EQ(cases.size(), 24u);
  std::mt19937_64 rng(314159);
  for (const ThreeAxisCase& c : cases) {
    SCOPED_TRACE(c.seq);
    const EulerSequence seq = EulerSequence::parse(c.seq);
    int compared = 0;
    for (int n = 0; n < 1000; ++n) {
      const double a = jt::uniform(rng, -kPi, kPi);
      const double b = c.proper ? jt::uniform(rng, 0.0, kPi) : jt::uniform(rng, -kPi / 2, kPi / 2);
      const double g = jt::uniform(rng, -kPi, kPi);
      rot::EulerAngles e;
      e.sequence = seq;
      e.angles = {a, b, g};
      const Eigen::Quaterniond q = rot::to_quaternion(e);
      // Both quaternion signs must give the same answer.
      for (const Eigen::Quaterniond& qs : {q, Eigen::Quaterniond(-q.coeffs())}) {
        const rot::EulerDecomposition d = rot::from_quaternion(seq, qs);
        EXPECT_EQ(d.euler.sequence, seq);
        EXPECT_EQ(d.residual, 0.0);
        ASSERT_LT(rotation_gap(rot::to_quaternion(d.euler), q), 1e-13)
            << "angles in " << e.angles.transpose() << " out " << d.euler.angles.transpose();
        const Eigen::Vector3d& o = d.euler.angles;
        EXPECT_GT(o[0], -kPi);
        EXPECT_LE(o[0], kPi);
        EXPECT_GT(o[2], -kPi);
        EXPECT_LE(o[2], kPi);
        if (c.proper) {
          EXPECT_GE(o[1], 0.0);
          EXPECT_LE(o[1], kPi);
        } else {
          EXPECT_GE(o[1], -kPi / 2);
          EXPECT_LE(o[1], kPi / 2);
        }
        // Distance from the singularity: |cos b| (Tait-Bryan) or |sin b| (proper).
        const double dist = c.proper ? std::abs(std::sin(b)) : std::abs(std::cos(b));
        if (dist > 1e-4) {
          EXPECT_FALSE(d.gimbal_lock);
          EXPECT_LT(angle_gap(o[0], a), 1e-10) << o.transpose() << " vs " << e.angles.transpose();
          EXPECT_NEAR(o[1], b, 1e-10);
          EXPECT_LT(angle_gap(o[2], g), 1e-10) << o.transpose() << " vs " << e.angles.transpose();
          ++compared;
        }
      }
    }
    EXPECT_GT(compared, 1900);
  }
}

TEST(EulerFromQuaternion, ThreeAxisOnHaarRandomRotations) {
  std::mt19937_64 rng(2718);
  for (const ThreeAxisCase& c : three_axis_cases()) {
    SCOPED_TRACE(c.seq);
    const EulerSequence seq = EulerSequence::parse(c.seq);
    for (int n = 0; n < 500; ++n) {
      const Eigen::Quaterniond q = jt::random_rotation(rng);
      const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
      EXPECT_LT(rotation_gap(rot::to_quaternion(d.euler), q), 1e-13);
      EXPECT_EQ(d.residual, 0.0);
    }
  }
}

TEST(EulerFromQuaternion, KnownAnglesOfOddAndProperSequences) {
  // Hand-picked angles so a sign error in a single formula shows up as a wrong number.
  struct Known {
    const char* seq;
    Eigen::Vector3d angles;
  };
  for (const Known& k : {Known{"zyx", {0.1, 0.2, 0.3}}, Known{"xzy", {-2.5, 1.1, 0.4}},
                         Known{"yxz", {3.0, -0.7, -3.0}}, Known{"ZYX", {0.1, 0.2, 0.3}},
                         Known{"XZY", {-2.5, 1.1, 0.4}}, Known{"zxz", {0.5, 2.0, -1.0}},
                         Known{"xzx", {-0.5, 0.3, 2.9}}, Known{"yzy", {1.5, 3.0, 0.1}},
                         Known{"ZYZ", {0.5, 2.0, -1.0}}, Known{"XYX", {-3.1, 0.2, 1.7}},
                         Known{"xyz", {0.25, -1.5, 2.0}}}) {
    SCOPED_TRACE(k.seq);
    rot::EulerAngles e;
    e.sequence = EulerSequence::parse(k.seq);
    e.angles = k.angles;
    const rot::EulerDecomposition d = rot::from_quaternion(e.sequence, rot::to_quaternion(e));
    EXPECT_LT((d.euler.angles - k.angles).norm(), 1e-12) << d.euler.angles.transpose();
    EXPECT_FALSE(d.gimbal_lock);
  }
}

TEST(EulerFromQuaternion, GimbalLockKeepsTheRotationAndZeroesTheLastAngle) {
  std::mt19937_64 rng(1618);
  for (const ThreeAxisCase& c : three_axis_cases()) {
    SCOPED_TRACE(c.seq);
    const EulerSequence seq = EulerSequence::parse(c.seq);
    const std::vector<double> middles =
        c.proper ? std::vector<double>{0.0, kPi} : std::vector<double>{kPi / 2, -kPi / 2};
    for (double b : middles) {
      for (int n = 0; n < 50; ++n) {
        rot::EulerAngles e;
        e.sequence = seq;
        e.angles = {jt::uniform(rng, -kPi, kPi), b, jt::uniform(rng, -kPi, kPi)};
        const Eigen::Quaterniond q = rot::to_quaternion(e);
        const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
        EXPECT_TRUE(d.gimbal_lock) << "b = " << b;
        EXPECT_LT(rotation_gap(rot::to_quaternion(d.euler), q), 1e-13)
            << d.euler.angles.transpose();
        EXPECT_NEAR(d.euler.angles[1], b, 1e-12);
        EXPECT_EQ(d.euler.angles[2], 0.0) << "last written angle must be zero";
        EXPECT_GT(d.euler.angles[0], -kPi);
        EXPECT_LE(d.euler.angles[0], kPi);
      }
    }
  }
}

TEST(EulerFromQuaternion, GimbalLockAbsorbedAngleByHand) {
  // Ry(π/2) Rx(c) = Rz(−c) Ry(π/2), so Rz(a) Ry(π/2) Rx(c) = Rz(a − c) Ry(π/2).
  const rot::EulerDecomposition d =
      rot::from_quaternion(EulerSequence::parse("zyx"), rot::to_quaternion(euler("zyx", 0.3, kPi / 2, 0.2)));
  EXPECT_TRUE(d.gimbal_lock);
  EXPECT_NEAR(d.euler.angles[0], 0.1, 1e-12);
  // Extrinsic XYZ (c, π/2, a) is the same rotation; its last angle is zeroed, its first
  // absorbs: Rz(a) Ry(π/2) Rx(c) = Ry(π/2) Rx(c − a).
  const rot::EulerDecomposition e =
      rot::from_quaternion(EulerSequence::parse("XYZ"), rot::to_quaternion(euler("XYZ", 0.2, kPi / 2, 0.3)));
  EXPECT_TRUE(e.gimbal_lock);
  EXPECT_NEAR(e.euler.angles[0], -0.1, 1e-12);
  EXPECT_EQ(e.euler.angles[2], 0.0);
  // Proper Euler at b = 0: Rz(a) Rz(c) = Rz(a + c).
  const rot::EulerDecomposition p =
      rot::from_quaternion(EulerSequence::parse("zxz"), rot::to_quaternion(euler("zxz", 0.4, 0.0, 0.5)));
  EXPECT_TRUE(p.gimbal_lock);
  EXPECT_NEAR(p.euler.angles[0], 0.9, 1e-12);
  EXPECT_EQ(p.euler.angles[1], 0.0);
}

TEST(EulerFromQuaternion, NearGimbalLockStaysAccurate) {
  // Regression: the last angle was read from matrix entries of size cos b, so 1e-9 from the
  // singularity the reconstructed rotation was off by ~1e-7. Now it is exact up to rounding
  // until the singularity is flagged (distance below 1e-12); beyond that, dropping the last
  // angle costs at most about distance · |c|.
  for (const ThreeAxisCase& c : three_axis_cases()) {
    SCOPED_TRACE(c.seq);
    const EulerSequence seq = EulerSequence::parse(c.seq);
    for (double eps : {1e-4, 1e-6, 1e-9, 1e-11, 1e-13, 1e-15}) {
      for (double side : {1.0, -1.0}) {
        const double b = c.proper ? (side > 0 ? eps : kPi - eps) : side * (kPi / 2 - eps);
        rot::EulerAngles e;
        e.sequence = seq;
        e.angles = {2.1, b, -0.8};
        const Eigen::Quaterniond q = rot::to_quaternion(e);
        const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
        const double gap = rotation_gap(rot::to_quaternion(d.euler), q);
        EXPECT_EQ(d.gimbal_lock, eps < 1e-12) << "eps " << eps;
        if (d.gimbal_lock) {
          EXPECT_LT(gap, 2.0 * eps + 1e-14) << "eps " << eps;
          EXPECT_EQ(d.euler.angles[2], 0.0);
        } else {
          EXPECT_LT(gap, 1e-14) << "eps " << eps << " angles " << d.euler.angles.transpose();
        }
        EXPECT_NEAR(d.euler.angles[1], b, 1e-12);
      }
    }
  }
}

// ------------------------------------------------------------------------------------------
// from_quaternion, two and one axes

TEST(EulerFromQuaternion, TwoAxisRepresentableRoundTripsExactly) {
  std::mt19937_64 rng(4242);
  for (const std::string& lower : kTwoAxis) {
    for (const std::string& s : {lower, upper(lower)}) {
      SCOPED_TRACE(s);
      const EulerSequence seq = EulerSequence::parse(s);
      std::vector<Eigen::Vector2d> samples = {{0.3, kPi / 2}, {0.3, -kPi / 2}, {-2.0, kPi},
                                              {kPi, 0.0},     {0.0, 0.0},      {1.0, 3.1}};
      for (int n = 0; n < 500; ++n) {
        samples.emplace_back(jt::uniform(rng, -kPi, kPi), jt::uniform(rng, -kPi, kPi));
      }
      for (const Eigen::Vector2d& ab : samples) {
        const Eigen::Quaterniond q = rot::to_quaternion(euler(s, ab[0], ab[1]));
        const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
        EXPECT_FALSE(d.gimbal_lock);
        EXPECT_LT(d.residual, 1e-14);
        EXPECT_LT(rotation_gap(rot::to_quaternion(d.euler), q), 1e-14);
        // The angles of a two-axis rotation are unique modulo 2π.
        EXPECT_LT(angle_gap(d.euler.angles[0], ab[0]), 1e-12)
            << ab.transpose() << " -> " << d.euler.angles.transpose();
        EXPECT_LT(angle_gap(d.euler.angles[1], ab[1]), 1e-12)
            << ab.transpose() << " -> " << d.euler.angles.transpose();
        EXPECT_EQ(d.euler.angles[2], 0.0);
        for (int i = 0; i < 2; ++i) {
          EXPECT_GT(d.euler.angles[i], -kPi);
          EXPECT_LE(d.euler.angles[i], kPi);
        }
      }
    }
  }
}

TEST(EulerFromQuaternion, TwoAxisResidualIsTheDistanceToTheNearestRepresentable) {
  std::mt19937_64 rng(777);
  for (const std::string& lower : kTwoAxis) {
    for (const std::string& s : {lower, upper(lower)}) {
      SCOPED_TRACE(s);
      const EulerSequence seq = EulerSequence::parse(s);
      for (int n = 0; n < 100; ++n) {
        const Eigen::Quaterniond q = jt::random_rotation(rng);
        const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
        const Eigen::Quaterniond fit = rot::to_quaternion(d.euler);
        EXPECT_GE(d.residual, 0.0);
        EXPECT_LE(d.residual, kPi / 2 + 1e-15);
        EXPECT_NEAR(rot::angular_distance(q, fit), d.residual, 1e-12);
        // Optimal: nothing nearby is closer (a local minimum of the distance)...
        for (int m = 0; m < 20; ++m) {
          rot::EulerAngles other = d.euler;
          other.angles[0] += jt::uniform(rng, -0.05, 0.05);
          other.angles[1] += jt::uniform(rng, -0.05, 0.05);
          EXPECT_GE(rot::angular_distance(q, rot::to_quaternion(other)), d.residual - 1e-12);
        }
      }
      // ...and nothing on a coarse global grid either.
      for (int n = 0; n < 5; ++n) {
        const Eigen::Quaterniond q = jt::random_rotation(rng);
        const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
        double best = kPi;
        for (int i = 0; i < 90; ++i) {
          for (int j = 0; j < 90; ++j) {
            best = std::min(best, rot::angular_distance(
                                      q, rot::to_quaternion(euler(s, -kPi + i * kPi / 45,
                                                                  -kPi + j * kPi / 45))));
          }
        }
        EXPECT_LE(d.residual, best + 1e-12);
        EXPECT_GT(d.residual, best - 0.08);  // grid spacing 4°
      }
    }
  }
}

TEST(EulerFromQuaternion, TwoAxisNotRepresentableHasPositiveResidual) {
  const EulerSequence zy = EulerSequence::parse("zy");
  // A pure rotation about the missing axis: the identity is the nearest, 0.5 away.
  const rot::EulerDecomposition d = rot::from_quaternion(zy, R('x', 0.5));
  EXPECT_NEAR(d.residual, 0.5, 1e-15);
  EXPECT_LT(d.euler.angles.norm(), 1e-15);
  // R = Rz(a) Ry(b) Rx(c) with generic b is off by asin |R(z, y)| = asin |cos b sin c|.
  const Eigen::Quaterniond q = R('z', 0.3) * R('y', 0.4) * R('x', 0.7);
  const rot::EulerDecomposition e = rot::from_quaternion(zy, q);
  EXPECT_NEAR(e.residual, std::asin(std::cos(0.4) * std::sin(0.7)), 1e-14);
  EXPECT_GT(e.residual, 0.5);
  EXPECT_NEAR(rot::angular_distance(q, rot::to_quaternion(e.euler)), e.residual, 1e-14);
  // Extrinsic "ZY" is R_y(b) R_z(a): missing the same x rotation applied last.
  const rot::EulerDecomposition f = rot::from_quaternion(EulerSequence::parse("ZY"), R('x', -0.25));
  EXPECT_NEAR(f.residual, 0.25, 1e-15);
  // The worst case: e_y maps onto ±e_z, R(z, y) = 1, distance π/2.
  const rot::EulerDecomposition g = rot::from_quaternion(zy, R('x', kPi / 2));
  EXPECT_NEAR(g.residual, kPi / 2, 1e-15);
  EXPECT_NEAR(rot::angular_distance(R('x', kPi / 2), rot::to_quaternion(g.euler)), kPi / 2,
              1e-14);
}

TEST(EulerFromQuaternion, TwoAxisResidualIsContinuousAtTheCompletedSingularity) {
  // Regression: the residual used to be the angle of the completing third axis. At the
  // singularity b = ±π/2 of the completed sequence every rotation R_z(a) R_y(b) R_x(c) is
  // representable, and next to it nearly so, yet |c| was reported (0.7 here); for the
  // extrinsic form the reconstruction was even wrong at b = π/2 exactly.
  for (const char* s : {"zy", "ZY"}) {
    SCOPED_TRACE(s);
    const EulerSequence seq = EulerSequence::parse(s);
    for (double eps : {0.0, 1e-12, 1e-6}) {
      const Eigen::Quaterniond q = seq.intrinsic()
                                       ? R('z', 0.3) * R('y', kPi / 2 - eps) * R('x', 0.7)
                                       : R('x', 0.7) * R('y', kPi / 2 - eps) * R('z', 0.3);
      const rot::EulerDecomposition d = rot::from_quaternion(seq, q);
      EXPECT_LT(d.residual, 1e-6) << "eps " << eps;
      EXPECT_NEAR(rot::angular_distance(q, rot::to_quaternion(d.euler)), d.residual, 1e-14);
      if (eps == 0.0) {
        EXPECT_LT(d.residual, 1e-15);
      }
    }
  }
  // At the singularity the rotation is exactly Rz(a − c) Ry(π/2).
  const rot::EulerDecomposition d = rot::from_quaternion(
      EulerSequence::parse("zy"), R('z', 0.3) * R('y', kPi / 2) * R('x', 0.7));
  EXPECT_NEAR(d.euler.angles[0], -0.4, 1e-14);
  EXPECT_NEAR(d.euler.angles[1], kPi / 2, 1e-14);
}

TEST(EulerFromQuaternion, OneAxis) {
  std::mt19937_64 rng(55);
  for (const char* s : {"x", "y", "z", "X", "Y", "Z"}) {
    SCOPED_TRACE(s);
    const EulerSequence seq = EulerSequence::parse(s);
    for (int n = 0; n < 200; ++n) {
      const double t = jt::uniform(rng, -kPi, kPi);
      const Eigen::Quaterniond q = rot::to_quaternion(euler(s, t));
      const rot::EulerDecomposition d = rot::from_quaternion(seq, Eigen::Quaterniond(-q.coeffs()));
      EXPECT_LT(angle_gap(d.euler.angles[0], t), 1e-14);
      EXPECT_GT(d.euler.angles[0], -kPi);
      EXPECT_LE(d.euler.angles[0], kPi);
      EXPECT_LT(d.residual, 1e-15);
      EXPECT_FALSE(d.gimbal_lock);
      EXPECT_EQ(d.euler.angles[1], 0.0);
      EXPECT_EQ(d.euler.angles[2], 0.0);
    }
  }
  // Not representable: Rx(0.8) Ry(0.3) has twist 0.8 about x and a 0.3 swing left over.
  const rot::EulerDecomposition d =
      rot::from_quaternion(EulerSequence::parse("x"), R('x', 0.8) * R('y', 0.3));
  EXPECT_NEAR(d.euler.angles[0], 0.8, 1e-15);
  EXPECT_NEAR(d.residual, 0.3, 1e-15);
  // The residual is the distance to the nearest rotation about the axis.
  for (int n = 0; n < 200; ++n) {
    const Eigen::Quaterniond q = jt::random_rotation(rng);
    const rot::EulerDecomposition e = rot::from_quaternion(EulerSequence::parse("Y"), q);
    EXPECT_NEAR(rot::angular_distance(q, rot::to_quaternion(e.euler)), e.residual, 1e-12);
    for (int m = 0; m < 10; ++m) {
      EXPECT_GE(rot::angular_distance(
                    q, R('y', e.euler.angles[0] + jt::uniform(rng, -0.1, 0.1))),
                e.residual - 1e-12);
    }
  }
  // Exactly π about the axis: the angle is π, not −π.
  const rot::EulerDecomposition pi =
      rot::from_quaternion(EulerSequence::parse("z"), Eigen::Quaterniond(0, 0, 0, -1));
  EXPECT_EQ(pi.euler.angles[0], kPi);
}

TEST(EulerFromQuaternion, ThrowsOnInvalidInput) {
  const EulerSequence zyx = EulerSequence::parse("zyx");
  EXPECT_THROW((void)rot::from_quaternion(EulerSequence{}, Eigen::Quaterniond::Identity()),
               InvalidInputError);
  EXPECT_THROW((void)rot::from_quaternion(zyx, Eigen::Quaterniond(0, 0, 0, 0)),
               InvalidInputError);
  EXPECT_THROW(
      (void)rot::from_quaternion(
          zyx, Eigen::Quaterniond(std::numeric_limits<double>::quiet_NaN(), 0, 0, 0)),
      InvalidInputError);
  // Non-unit input is normalised.
  const rot::EulerDecomposition d =
      rot::from_quaternion(zyx, Eigen::Quaterniond((R('z', 0.2) * R('y', 0.1)).coeffs() * 5.0));
  EXPECT_LT((d.euler.angles - Eigen::Vector3d(0.2, 0.1, 0.0)).norm(), 1e-14);
}

}  // namespace

// wrap_angle is x modulo 2π in (−π, π]: std::remainder's value, −π mapped to π, for angles
// near the range (its fast path) and far from it.
TEST(EulerWrapAngle, IsTheRemainderInTheConventionsRange) {
  constexpr double kPi = std::numbers::pi;
  auto reference = [](double x) {
    const double r = std::remainder(x, 2.0 * kPi);
    return r <= -kPi ? r + 2.0 * kPi : r;
  };
  std::mt19937_64 rng(5);
  for (const double scale : {1.0, 3.0, 3.2, 10.0, 1e6, 1e17}) {
    for (int i = 0; i < 2000; ++i) {
      const double x = jt::uniform(rng, -scale * kPi, scale * kPi);
      const double w = rot::wrap_angle(x);
      EXPECT_EQ(w, reference(x)) << x;
      EXPECT_GT(w, -kPi) << x;
      EXPECT_LE(w, kPi) << x;
    }
  }
  for (const double x : {0.0, kPi, -kPi, 3.0 * kPi, -3.0 * kPi, 2.0 * kPi, -2.0 * kPi, std::nextafter(kPi, 4.0), std::nextafter(-kPi, -4.0)}) {
    EXPECT_EQ(rot::wrap_angle(x), reference(x)) << x;
  }
  EXPECT_EQ(rot::wrap_angle(-kPi), kPi);
  EXPECT_EQ(rot::wrap_angle(1.0), 1.0);
}

// Tests of the soft-primitive kernel, the implicit field and its grid index.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "jointlimits/core/error.hpp"
#include "jointlimits/field/implicit_field.hpp"
#include "jointlimits/testing/numerical.hpp"

namespace jl = jointlimits;
using jl::field::Field2;
using jl::field::Field3;
using jl::field::FieldParams;
using jl::field::Voxel;
using jl::field::VoxelParams;

namespace {

template <int D>
std::vector<Eigen::Matrix<double, D, 1>> ball_samples(std::size_t n, double radius, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Matrix<double, D, 1>> out;
  while (out.size() < n) {
    Eigen::Matrix<double, D, 1> p;
    for (int a = 0; a < D; ++a) p[a] = jl::testing::uniform(rng, -radius, radius);
    if (p.norm() < radius) out.push_back(p);
  }
  return out;
}

template <int D>
Eigen::Matrix<double, D, 1> random_direction(std::mt19937_64& rng) {
  Eigen::Matrix<double, D, 1> p;
  do {
    for (int a = 0; a < D; ++a) p[a] = jl::testing::uniform(rng, -1.0, 1.0);
  } while (p.norm() < 0.1 || p.norm() > 1.0);
  return p.normalized();
}

}  // namespace

TEST(FieldKernel, MatchesEquationTwoAndIsC1) {
  const double e = 0.3, k = 20.0;
  const double R = e + 2.0 / k;
  EXPECT_DOUBLE_EQ(jl::field::kernel_value(0.0, e, k), k * e + 1.0);
  EXPECT_DOUBLE_EQ(jl::field::kernel_value(0.1, e, k), -k * 0.1 + k * e + 1.0);
  const double d = e + 0.5 * (R - e);
  EXPECT_DOUBLE_EQ(jl::field::kernel_value(d, e, k), 0.25 * std::pow(k * (d - e) - 2.0, 2));
  // Continuity and slope at e; zero value and slope at R; zero beyond.
  const double eps = 1e-9;
  EXPECT_NEAR(jl::field::kernel_value(e - eps, e, k), 1.0, 1e-6);
  EXPECT_NEAR(jl::field::kernel_value(e + eps, e, k), 1.0, 1e-6);
  EXPECT_NEAR(jl::field::kernel_derivative(e - eps, e, k), -k, 1e-6);
  EXPECT_NEAR(jl::field::kernel_derivative(e + eps, e, k), -k, 1e-6);
  EXPECT_NEAR(jl::field::kernel_value(R - eps, e, k), 0.0, 1e-12);
  EXPECT_NEAR(jl::field::kernel_derivative(R - eps, e, k), 0.0, 1e-6);
  EXPECT_EQ(jl::field::kernel_value(R + 0.01, e, k), 0.0);
  EXPECT_EQ(jl::field::kernel_derivative(R + 0.01, e, k), 0.0);
  for (double x = 0.01; x < R + 0.05; x += 0.013) {
    const double h = 1e-8;
    const double fd = (jl::field::kernel_value(x + h, e, k) - jl::field::kernel_value(x - h, e, k)) / (2 * h);
    EXPECT_NEAR(jl::field::kernel_derivative(x, e, k), fd, 1e-5) << "d = " << x;
  }
}

TEST(FieldParamsTest, RejectsInconsistentParameters) {
  std::vector<Voxel<3>> v(1);
  v[0].width = 1.0;
  FieldParams p;
  p.support = 0.05;  // below 2 / stiffness: no linear core
  EXPECT_THROW(Field3(v, p), jl::InvalidInputError);
  p = {};
  p.iso = 100.0;  // above the peak of one primitive
  EXPECT_THROW(Field3(v, p), jl::InvalidInputError);
  p = {};
  p.stiffness = std::nan("");
  EXPECT_THROW(Field3(v, p), jl::InvalidInputError);
  EXPECT_THROW(Field3({}, FieldParams{}), jl::InvalidInputError);
  v[0].width = -1.0;
  EXPECT_THROW(Field3(v, FieldParams{}), jl::InvalidInputError);
}

TEST(FieldPrimitive, LoneVoxelHasThePaperProfileInVoxelUnits) {
  // One voxel of width w: R = support·w, k = stiffness / w, e = R − 2/k; peak k e + 1.
  const double w = 0.04;
  std::vector<Voxel<3>> v(1);
  v[0].width = w;
  v[0].center = Eigen::Vector3d(0.1, -0.2, 0.3);
  const FieldParams p;
  const Field3 f(v, p);
  const double k = p.stiffness / w;
  const double R = p.support * w;
  const double e = R - 2.0 / k;
  EXPECT_NEAR(f.value(v[0].center), k * e + 1.0, 1e-9);
  EXPECT_NEAR(f.value(v[0].center + Eigen::Vector3d(0.5 * w, 0, 0)), k * (e - 0.5 * w) + 1.0, 1e-9);
  EXPECT_EQ(f.value(v[0].center + Eigen::Vector3d(0, 0, 1.01 * R)), 0.0);
  // The valid set of a lone voxel is the ball where k (e − d) + 1 ≥ iso.
  const double d_iso = e - (p.iso - 1.0) / k;
  EXPECT_TRUE(f.contains(v[0].center + Eigen::Vector3d(0, 0.99 * d_iso, 0)));
  EXPECT_FALSE(f.contains(v[0].center + Eigen::Vector3d(0, 1.01 * d_iso, 0)));
}

template <int D>
void check_index_and_gradient(std::uint64_t seed) {
  const auto pts = ball_samples<D>(20000, 0.5, seed);
  const auto f = jl::field::ImplicitField<D>::learn(pts);
  std::mt19937_64 rng(seed + 1);
  int near_surface = 0;
  for (int i = 0; i < 3000; ++i) {
    Eigen::Matrix<double, D, 1> p = random_direction<D>(rng) * jl::testing::uniform(rng, 0.0, 0.7);
    const auto a = f.evaluate(p);
    const auto b = f.evaluate_naive(p);
    ASSERT_NEAR(a.value, b.value, 1e-9 * (1.0 + std::abs(b.value)));
    ASSERT_NEAR(f.value(p), b.value, 1e-9 * (1.0 + std::abs(b.value)));
    ASSERT_NEAR(f.value_naive(p), b.value, 1e-9 * (1.0 + std::abs(b.value)));
    ASSERT_LT((a.gradient - b.gradient).norm(), 1e-7 * (1.0 + b.gradient.norm()));
    if (std::abs(a.value - f.params().iso) < 3.0) ++near_surface;
    // Finite differences away from the kinks (primitive centres and the e / R spheres): the
    // kernel is C¹ but not C², so take a small step and a relative tolerance.
    const Eigen::VectorXd x = p.template cast<double>();
    auto fx = [&](const Eigen::VectorXd& y) { return f.value(Eigen::Matrix<double, D, 1>(y)); };
    const Eigen::VectorXd fd = jl::testing::numerical_gradient(fx, x, 1e-7);
    ASSERT_LT((fd - a.gradient.template cast<double>()).norm(), 1e-4 * (1.0 + a.gradient.norm()))
        << "at " << p.transpose();
  }
  EXPECT_GT(near_surface, 20);  // the sweep did test the boundary region
}

TEST(FieldIndex, MatchesNaiveSumAndFiniteDifferences3D) { check_index_and_gradient<3>(7); }
TEST(FieldIndex, MatchesNaiveSumAndFiniteDifferences2D) { check_index_and_gradient<2>(8); }

TEST(FieldIndex, ZeroOutsideSupportAndNonFiniteQueries) {
  const auto f = Field3::learn(ball_samples<3>(5000, 0.5, 3));
  EXPECT_EQ(f.value(Eigen::Vector3d(5, 5, 5)), 0.0);
  EXPECT_EQ(f.evaluate(Eigen::Vector3d(-5, 0, 0)).value, 0.0);
  EXPECT_EQ(f.value(Eigen::Vector3d(std::nan(""), 0, 0)), 0.0);
  EXPECT_FALSE(f.contains(Eigen::Vector3d(std::nan(""), 0, 0)));
  for (int a = 0; a < 3; ++a) {
    EXPECT_LT(f.support_lower()[a], -0.45);
    EXPECT_GT(f.support_upper()[a], 0.45);
  }
}

// Voxels spread far wider than their sizes (a centre far off, as in a damaged model file) are
// refused with an error before the grid index is sized, not cast into an overflowing grid. A
// spread the index's growth can still absorb is built.
TEST(FieldIndex, RefusesVoxelsSpreadFarWiderThanTheirSizes) {
  std::vector<Voxel<3>> v{{Eigen::Vector3d(0.0, 0.0, 0.0), 0.5, 0}, {Eigen::Vector3d(0.2, 0.1, 0.0), 0.5, 0}};
  v.push_back({Eigen::Vector3d(0.0, 0.0, 7.7e82), 0.5, 0});
  EXPECT_THROW(Field3(v, FieldParams{}), jl::InvalidInputError);
  v.back().center.z() = 1e4;
  const Field3 wide(v, FieldParams{});
  EXPECT_GT(wide.value(Eigen::Vector3d(0.0, 0.0, 0.0)), wide.params().iso);
  EXPECT_GT(wide.value(Eigen::Vector3d(0.0, 0.0, 1e4)), wide.params().iso);
}

template <int D>
void check_known_region(double min_inside, std::uint64_t seed) {
  const double r = 0.5;
  const auto train = ball_samples<D>(D == 3 ? 100000 : 20000, r, seed);
  jl::field::VoxelReport rep;
  const auto f = jl::field::ImplicitField<D>::learn(train, {}, {}, &rep);
  const auto fresh = ball_samples<D>(20000, r, seed + 100);
  std::size_t accepted = 0;
  for (const auto& p : fresh) accepted += f.contains(p);
  EXPECT_GE(static_cast<double>(accepted) / fresh.size(), min_inside);
  // Clearly outside: beyond the radius by two finest voxels (and far away).
  const double finest = rep.coarse_width / std::ldexp(1.0, rep.max_depth);
  std::mt19937_64 rng(seed + 200);
  std::size_t rejected = 0;
  const int probes = 20000;
  for (int i = 0; i < probes; ++i) {
    const double s = jl::testing::uniform(rng, r + 2.0 * finest, 2.0 * r);
    rejected += !f.contains(random_direction<D>(rng) * s);
  }
  EXPECT_EQ(rejected, static_cast<std::size_t>(probes));
}

TEST(FieldLearn, KnownBallAcceptsFreshInsideRejectsOutside3D) { check_known_region<3>(0.99, 11); }
TEST(FieldLearn, KnownDiskAcceptsFreshInsideRejectsOutside2D) { check_known_region<2>(0.99, 12); }

TEST(FieldLearn, PaperLiteralHalfWidthSupportFallsApart) {
  // docs/field.md: with R = w/2 neighbouring primitives only touch, so F ≥ iso only in small
  // balls around the centres. Measured here so the claim in the docs cannot rot.
  const auto train = ball_samples<3>(50000, 0.5, 21);
  FieldParams literal;
  literal.support = 0.5;
  const auto f_literal = Field3::learn(train, {}, literal);
  const auto f_default = Field3::learn(train);
  const auto fresh = ball_samples<3>(10000, 0.45, 22);
  std::size_t a_literal = 0, a_default = 0;
  for (const auto& p : fresh) {
    a_literal += f_literal.contains(p);
    a_default += f_default.contains(p);
  }
  EXPECT_LT(static_cast<double>(a_literal) / fresh.size(), 0.05);
  EXPECT_GT(static_cast<double>(a_default) / fresh.size(), 0.99);
}

TEST(FieldShared, TwoAndThreeDimensionsAgreeOnAPlane) {
  // The same voxels seen in 2-D and (with z = 0) in 3-D give the same field on z = 0: one
  // kernel and one accumulation serve both.
  std::mt19937_64 rng(5);
  std::vector<Voxel<2>> v2;
  std::vector<Voxel<3>> v3;
  for (int i = 0; i < 200; ++i) {
    Voxel<2> a;
    a.center = Eigen::Vector2d(jl::testing::uniform(rng, -1, 1), jl::testing::uniform(rng, -1, 1));
    a.width = jl::testing::uniform(rng, 0.05, 0.3);
    v2.push_back(a);
    Voxel<3> b;
    b.center = Eigen::Vector3d(a.center.x(), a.center.y(), 0.0);
    b.width = a.width;
    v3.push_back(b);
  }
  const Field2 f2(v2, FieldParams{});
  const Field3 f3(v3, FieldParams{});
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector2d p(jl::testing::uniform(rng, -1.2, 1.2), jl::testing::uniform(rng, -1.2, 1.2));
    const auto a = f2.evaluate(p);
    const auto b = f3.evaluate(Eigen::Vector3d(p.x(), p.y(), 0.0));
    ASSERT_NEAR(a.value, b.value, 1e-9);
    ASSERT_NEAR(a.gradient.x(), b.gradient.x(), 1e-7);
    ASSERT_NEAR(a.gradient.y(), b.gradient.y(), 1e-7);
    ASSERT_NEAR(b.gradient.z(), 0.0, 1e-12);
  }
}

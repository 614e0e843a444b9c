// Tests of src/solver/centre_index.hpp, the projection's seed candidates: a joint's primitive
// centres nearest to a pose, against a brute-force search over every centre.
#include "../../src/solver/centre_index.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "jointlimits/field/implicit_field.hpp"
#include "jointlimits/limits/joint_limit.hpp"
#include "jointlimits/rotation/euler.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace {

namespace jl = jointlimits;
using jl::limits::JointPose;
using jl::solver::detail::CentreIndex;
constexpr double kPi = std::numbers::pi;

// Squared distance on the torus (each angle difference wrapped), the metric the index promises.
double torus2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const double x = jl::rotation::wrap_angle(a[0] - b[0]), y = jl::rotation::wrap_angle(a[1] - b[1]);
  return x * x + y * y;
}

// Squared chordal distance of unit quaternions with q ≡ −q.
double chordal2(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return std::min((a.coeffs() - b.coeffs()).squaredNorm(), (a.coeffs() + b.coeffs()).squaredNorm());
}

// The k smallest of `all`, increasing.
std::vector<double> smallest(std::vector<double> all, std::size_t k) {
  std::sort(all.begin(), all.end());
  all.resize(std::min(k, all.size()));
  return all;
}

// The index's answer for one query against brute force: as many centres as asked (or all),
// nearest first, each a stored centre, and their distances the k smallest of every centre's.
template <class Distance, class Centre>
void expect_nearest(const CentreIndex& index, const JointPose& query, std::size_t k, const std::vector<Centre>& centres,
                    Distance distance2, Centre (*of)(const JointPose&)) {
  std::vector<double> all;
  for (const Centre& c : centres) all.push_back(distance2(c));
  const std::vector<double> want = smallest(all, k);
  std::vector<JointPose> got, again;
  std::vector<std::size_t> indices;
  index.nearest(query, k, got);
  ASSERT_EQ(got.size(), want.size()) << "k = " << k;
  // The overload with indices gives the same centres, each centre(index).
  index.nearest(query, k, again, indices);
  ASSERT_EQ(again.size(), got.size());
  ASSERT_EQ(indices.size(), got.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(of(again[i]), of(got[i])) << "rank " << i;
    EXPECT_EQ(of(index.centre(indices[i], query.dof)), of(got[i])) << "rank " << i;
  }
  double previous = -1.0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const Centre c = of(got[i]);
    const double d2 = distance2(c);
    EXPECT_NEAR(d2, want[i], 1e-12) << "k = " << k << ", rank " << i;
    EXPECT_GE(d2, previous - 1e-12) << "not nearest first, rank " << i;
    previous = d2;
    const bool stored = std::any_of(centres.begin(), centres.end(), [&](const Centre& s) { return (s - c).norm() < 1e-12; });
    EXPECT_TRUE(stored) << "rank " << i << " is not a stored centre";
  }
}

Eigen::Vector2d angles_of(const JointPose& p) { return p.angles; }

// Elbow-like centres over the whole torus and past ±π (a margin widens a field's range beyond
// the seam), with a cluster across the seam; queries anywhere, also turns away from (−π, π]
// (the index wraps them), and near the seam, so that the images of the query one turn away
// are needed (a centre at 3.1 is 0.08 from −3.1). k up to more than the centres: the tree with
// its images, and the brute force the index falls back on when every centre is asked for.
TEST(CentreIndex, AnglesNearestOnTheTorusMatchBruteForce) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> wide(-kPi - 0.3, kPi + 0.3), seam(2.9, 3.4), any(-12.0, 12.0);
  std::vector<jl::field::Voxel<2>> voxels;
  std::vector<Eigen::Vector2d> centres;
  for (int i = 0; i < 400; ++i) {
    jl::field::Voxel<2> v;
    v.center = i < 300 ? Eigen::Vector2d(wide(rng), wide(rng)) : Eigen::Vector2d(seam(rng), (i % 2 == 0 ? -1.0 : 1.0) * seam(rng));
    v.width = 0.05;
    v.count = 1;
    voxels.push_back(v);
    centres.push_back(v.center);
  }
  const auto limit = jl::limits::JointLimit::euler_field("elbow", jl::rotation::EulerSequence::parse("zy"),
                                                          jl::field::Field2(voxels, jl::field::FieldParams{}));
  const CentreIndex index(limit);
  ASSERT_EQ(index.size(), centres.size());
  for (int q = 0; q < 300; ++q) {
    // Every third query sits near the seam, where the images matter most.
    const JointPose query = q % 3 == 0 ? JointPose::of_angles((q % 2 == 0 ? -1.0 : 1.0) * seam(rng), seam(rng) - 2.0 * kPi)
                                       : JointPose::of_angles(any(rng), any(rng));
    for (std::size_t k : {1u, 4u, 17u, 56u, 400u, 1000u}) {
      expect_nearest(index, query, k, centres, [&](const Eigen::Vector2d& c) { return torus2(query.angles, c); }, &angles_of);
    }
    if (q % 10 == 0) {  // most centres, by the tree and its images (a centre met twice keeps its nearer image)
      for (std::size_t k : {200u, 399u}) {
        expect_nearest(index, query, k, centres, [&](const Eigen::Vector2d& c) { return torus2(query.angles, c); }, &angles_of);
      }
    }
  }
}

Eigen::Vector4d wxyz_of(const JointPose& p) { return jl::rotation::to_wxyz(p.rotation); }

// Shoulder-like centres (quaternion field voxels in the (qx, qy, qz) ball, w ≥ 0 recovered), some
// near the w = 0 equator where q and −q both matter; Haar-uniform queries of either sign.
TEST(CentreIndex, QuaternionsNearestUpToSignMatchBruteForce) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal;
  std::vector<jl::field::Voxel<3>> voxels;
  std::vector<Eigen::Quaterniond> centres;
  for (int i = 0; i < 500; ++i) {
    Eigen::Vector4d w(normal(rng), normal(rng), normal(rng), normal(rng));
    if (i % 5 == 0) w[0] = 0.02 * normal(rng);  // near the equator
    w.normalize();
    if (w[0] < 0.0) w = -w;
    jl::field::Voxel<3> v;
    v.center = w.tail<3>();
    v.width = 0.05;
    v.count = 1;
    voxels.push_back(v);
    centres.push_back(jl::rotation::unembed(v.center));
  }
  const CentreIndex index(jl::limits::JointLimit::quaternion_field("shoulder", jl::field::Field3(voxels, jl::field::FieldParams{})));
  ASSERT_EQ(index.size(), 2 * centres.size());  // both signs are stored
  std::vector<Eigen::Vector4d> stored;
  for (const Eigen::Quaterniond& c : centres) {
    stored.push_back(jl::rotation::to_wxyz(c));
    stored.push_back(-jl::rotation::to_wxyz(c));
  }
  for (int q = 0; q < 300; ++q) {
    Eigen::Vector4d w(normal(rng), normal(rng), normal(rng), normal(rng));
    w.normalize();
    const Eigen::Quaterniond r = jl::rotation::from_wxyz(w[0], w[1], w[2], w[3]);
    const JointPose query = JointPose::of_rotation(q % 2 == 0 ? r : Eigen::Quaterniond(-r.coeffs()));
    // Either sign of the query, the same answer: the stored copy of each centre nearer to it
    // is at the chordal distance min(|q − c|, |q + c|).
    const Eigen::Vector4d canonical = w[0] >= 0.0 ? w : Eigen::Vector4d(-w);
    const auto d2 = [&](const Eigen::Vector4d& c) { return (canonical - c).squaredNorm(); };
    for (std::size_t k : {1u, 4u, 9u, 56u}) {
      expect_nearest(index, query, k, stored, d2, &wxyz_of);
      std::vector<JointPose> got;
      index.nearest(query, k, got);
      for (const JointPose& g : got) EXPECT_NEAR(d2(wxyz_of(g)), chordal2(query.rotation, g.rotation), 1e-12);
    }
  }
}

}  // namespace

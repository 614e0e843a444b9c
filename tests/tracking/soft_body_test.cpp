// Tests of the soft-object body shape (tracking/soft_body.hpp): the kernel, the skin of an
// isolated metaball, D against a brute-force field on skin points found by bisection, the
// Jacobian against central differences through kinematics::retract, bulk evaluation in both
// layouts (with a rough timing), invariances, mirror symmetry and robust weights.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <random>

#include "jointlimits/core/error.hpp"
#include "jointlimits/kinematics/body.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/testing/numerical.hpp"
#include "jointlimits/tracking/soft_body.hpp"

namespace jl = jointlimits;
namespace kin = jl::kinematics;
namespace tr = jl::tracking;
using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

namespace {

const Matrix3d kS = Vector3d(1.0, 1.0, -1.0).asDiagonal();

struct Posed {
  kin::BodyData kin;
  tr::SoftBodyData data;
};

Posed place(const tr::SoftBody& sb, const kin::BodyPose& pose) {
  Posed p;
  kin::forward_kinematics(sb.body(), pose, p.kin);
  sb.prepare(p.kin, p.data);
  return p;
}

Vector3d random_vector(std::mt19937_64& rng, double r) {
  return {jl::testing::uniform(rng, -r, r), jl::testing::uniform(rng, -r, r), jl::testing::uniform(rng, -r, r)};
}

// A plausible pose of the built-in upper body: any thorax pose and shoulder rotation, elbows
// and wrists within human-like ranges, the neck near upright.
kin::BodyPose random_pose(const kin::Body& body, std::mt19937_64& rng) {
  kin::BodyPose p = body.neutral_pose();
  p.root_translation = random_vector(rng, 1.0);
  for (int j = 0; j < body.size(); ++j) {
    kin::JointState& s = p.joints[static_cast<std::size_t>(j)];
    const std::string& n = body.joint(j).name;
    s.rotation = n == "neck" ? jl::rotation::exp(random_vector(rng, 0.4)) : jl::testing::random_rotation(rng);
    if (n.ends_with("elbow")) s.angles = {jl::testing::uniform(rng, 0.0, 2.5), jl::testing::uniform(rng, -1.4, 1.4)};
    if (n.ends_with("wrist")) s.angles = {jl::testing::uniform(rng, -1.0, 1.0), jl::testing::uniform(rng, -0.4, 0.4)};
  }
  return p;
}

// Brute force, independent of the soft body's segments and bounding spheres: the field of every
// metaball at x, summed (kSum) or per joint and maximised (kNearestSegment).
double reference_distance(const tr::SoftBody& sb, const kin::BodyData& k, const Vector3d& x) {
  std::vector<double> per_joint(static_cast<std::size_t>(sb.body().size()), 0.0);
  for (const tr::Metaball& m : sb.metaballs()) {
    const kin::Frame& f = k.frames[static_cast<std::size_t>(m.joint)];
    const Vector3d u = (f.rotation * m.orientation.toRotationMatrix()).transpose() * (x - f.origin - f.rotation * m.centre);
    per_joint[static_cast<std::size_t>(m.joint)] += sb.kernel(u.cwiseQuotient(m.semi_axes).squaredNorm());
  }
  const double F = sb.params().attachment == tr::Attachment::kSum ? std::accumulate(per_joint.begin(), per_joint.end(), 0.0)
                                                                   : *std::max_element(per_joint.begin(), per_joint.end());
  return sb.params().level - F;
}

// A point of the reference skin on the ray from `from` (inside) along `dir`, by bisection; false
// if the far end of the ray is not outside.
bool skin_point(const tr::SoftBody& sb, const kin::BodyData& k, const Vector3d& from, const Vector3d& dir, Vector3d& out) {
  double lo = 0.0, hi = 2.0;
  if (!(reference_distance(sb, k, from) < 0.0) || !(reference_distance(sb, k, from + hi * dir) > 0.0)) return false;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (reference_distance(sb, k, from + mid * dir) < 0.0 ? lo : hi) = mid;
  }
  out = from + 0.5 * (lo + hi) * dir;
  return true;
}

// Points near the skin at a pose: skin points from random metaball centres, moved by up to
// `spread` metres.
Eigen::Matrix3Xd points_near_skin(const tr::SoftBody& sb, const Posed& p, int count, double spread, std::mt19937_64& rng) {
  Eigen::Matrix3Xd X(3, count);
  int n = 0;
  while (n < count) {
    const auto i = static_cast<std::size_t>(rng() % sb.metaballs().size());
    Vector3d x;
    if (!skin_point(sb, p.kin, p.data.centre[i], jl::testing::random_unit_vector(rng), x)) continue;
    X.col(n++) = x + random_vector(rng, spread);
  }
  return X;
}

}  // namespace

TEST(SoftBodyField, KernelIsOneAtTheCentreLevelOnTheSemiAxesAndZeroAtTheSupport) {
  for (const double level : {0.5, 0.3}) {
    tr::SoftBodyParams params;
    params.level = level;
    const tr::SoftBody sb = tr::upper_body_soft_body({}, {}, params);
    const double s2 = params.support * params.support;
    EXPECT_DOUBLE_EQ(sb.kernel(0.0), 1.0);
    EXPECT_NEAR(sb.kernel(1.0), level, 1e-14);
    EXPECT_EQ(sb.kernel(s2), 0.0);
    EXPECT_EQ(sb.kernel(1e9), 0.0);
    EXPECT_GT(sb.kernel(s2 * (1 - 1e-9)), 0.0);
    EXPECT_LT(sb.kernel(s2 * (1 - 1e-9)), 1e-9);  // continuous at the cut
    EXPECT_LT(sb.kappa(), std::log(1.0 / level));  // the cut takes e_c off: a slightly slower decay
    EXPECT_GT(sb.kappa(), 0.95 * std::log(1.0 / level));
    for (double s = 0.0; s < s2; s += 0.01) EXPECT_GT(sb.kernel(s), sb.kernel(s + 0.01)) << s;
  }
}

TEST(SoftBodyField, SkinOfAnIsolatedMetaballIsItsEllipsoid) {
  kin::JointSpec root;
  root.name = "root";
  root.type = kin::JointType::kFixed;
  root.offset = {0.3, -0.2, 1.0};
  root.rest = jl::rotation::exp({0.3, 0.5, -0.2});
  tr::Metaball m;
  m.centre = {0.02, 0.05, -0.01};
  m.semi_axes = {0.10, 0.05, 0.03};
  m.orientation = jl::rotation::exp({-0.4, 0.1, 0.9});
  const tr::SoftBody sb(kin::Body({root}), {m});
  const Posed p = place(sb, sb.body().neutral_pose());
  const Vector3d C = p.kin.point(0, m.centre);
  const Matrix3d A = p.kin.frames[0].rotation * m.orientation.toRotationMatrix();
  EXPECT_NEAR(sb.distance(p.data, C).distance, 0.5 - 1.0, 1e-15);
  for (int k = 0; k < 3; ++k) {
    for (const double s : {1.0, -1.0}) {
      const Vector3d axis = s * m.semi_axes[k] * A.col(k);
      EXPECT_NEAR(sb.distance(p.data, C + axis).distance, 0.0, 1e-14) << k;
      EXPECT_LT(sb.distance(p.data, C + 0.9 * axis).distance, 0.0) << k;
      EXPECT_GT(sb.distance(p.data, C + 1.1 * axis).distance, 0.0) << k;
      // Outward along a semi-axis, D grows at 2 κ e^{−κ} / (1 − e_c) per unit of ρ.
      const double slope = sb.distance(p.data, C + axis).gradient.dot(A.col(k) * s) * m.semi_axes[k];
      const double e_c = std::exp(-sb.kappa() * sb.params().support * sb.params().support);
      EXPECT_NEAR(slope, 2.0 * sb.kappa() * std::exp(-sb.kappa()) / (1.0 - e_c), 1e-12);
    }
  }
  const tr::PointDistance far = sb.distance(p.data, C + Vector3d(1.0, 0.0, 0.0));
  EXPECT_EQ(far.distance, 0.5);
  EXPECT_EQ(far.segment, -1);
  EXPECT_EQ(far.gradient.norm(), 0.0);
  EXPECT_EQ(sb.distance(p.data, Vector3d(std::nan(""), 0.0, 0.0)).distance, 0.5);
}

// The radial residual ψ(D) / |∇ψ| (SoftBody::radial, the tracker's option) is the Euclidean
// distance to a spherical metaball's skin, inside and out; D / |∇D| is not, away from the skin.
TEST(SoftBodyField, RadialResidualIsTheDistanceToASphericalMetaball) {
  kin::JointSpec root;
  root.name = "root";
  root.type = kin::JointType::kFixed;
  root.offset = {0.1, 0.2, 2.0};
  tr::Metaball m;
  m.semi_axes = Vector3d::Constant(0.05);
  const tr::SoftBody sb(kin::Body({root}), {m});
  const Posed p = place(sb, sb.body().neutral_pose());
  const Vector3d C = p.kin.point(0, m.centre);
  const Vector3d u = Vector3d(0.3, -0.5, 0.8).normalized();
  double taubin_at_two = 0.0;
  // From ρ = 0.5 (the radial branch's inner end) to just inside the support (2.5).
  for (const double rho : {0.5, 0.6, 0.8, 0.95, 1.0, 1.05, 1.3, 1.7, 2.0, 2.4}) {
    const tr::PointDistance d = sb.distance(p.data, C + rho * 0.05 * u);
    double slope = 0.0;
    const double psi = sb.radial(d.distance, &slope);
    EXPECT_NEAR(psi, rho - 1.0, 1e-9) << rho;
    EXPECT_NEAR(psi / (slope * d.gradient.norm()), (rho - 1.0) * 0.05, 1e-9) << rho;
    // The slope is dψ/dD (central differences in D).
    const double h = 1e-6;
    EXPECT_NEAR(slope, (sb.radial(d.distance + h) - sb.radial(d.distance - h)) / (2.0 * h), 1e-5 * slope) << rho;
    if (rho == 2.0) taubin_at_two = d.distance / d.gradient.norm();
  }
  EXPECT_GT(taubin_at_two, 2.0 * 0.05);  // D / |∇D| at one radius outside: more than twice it
  // Deeper than ρ² = ¼ and where overlapping fields exceed 1, ψ continues, increasing and C¹.
  double previous = -1e300;
  for (double d = -0.9; d < 0.5; d += 0.01) {
    double slope = 0.0;
    const double psi = sb.radial(d, &slope);
    EXPECT_GT(psi, previous) << d;
    EXPECT_GT(slope, 0.0) << d;
    EXPECT_TRUE(std::isfinite(psi) && std::isfinite(slope)) << d;
    previous = psi;
  }
  EXPECT_NEAR(sb.radial(0.5), sb.params().support - 1.0, 1e-12);  // beyond the support
}

TEST(SoftBodyDistance, VanishesOnSkinPointsOfTheSummedFieldAndHasTheRightSignAcrossIt) {
  std::mt19937_64 rng(21);
  for (const tr::Attachment a : {tr::Attachment::kSum, tr::Attachment::kNearestSegment}) {
    tr::SoftBodyParams params;
    params.attachment = a;
    const tr::SoftBody sb = tr::upper_body_soft_body({}, {}, params);
    for (int trial = 0; trial < 5; ++trial) {
      const Posed p = place(sb, trial == 0 ? sb.body().neutral_pose() : random_pose(sb.body(), rng));
      int checked = 0;
      for (int ray = 0; ray < 100; ++ray) {
        const auto i = static_cast<std::size_t>(rng() % sb.metaballs().size());
        const Vector3d dir = jl::testing::random_unit_vector(rng);
        Vector3d x;
        if (!skin_point(sb, p.kin, p.data.centre[i], dir, x)) continue;
        ++checked;
        EXPECT_NEAR(sb.distance(p.data, x).distance, 0.0, 1e-12);
        EXPECT_LT(sb.distance(p.data, x - 0.005 * dir).distance, 0.0);
        EXPECT_GT(sb.distance(p.data, x + 0.005 * dir).distance, 0.0);
      }
      EXPECT_GT(checked, 90);
      for (int n = 0; n < 300; ++n) {  // anywhere near the body: the bounding spheres drop nothing
        const Vector3d x = p.data.centre[static_cast<std::size_t>(rng() % sb.metaballs().size())] + random_vector(rng, 0.4);
        EXPECT_NEAR(sb.distance(p.data, x).distance, reference_distance(sb, p.kin, x), 1e-13);
      }
    }
  }
}

TEST(SoftBodyDistance, JacobianMatchesCentralDifferencesThroughRetract) {
  std::mt19937_64 rng(8);
  for (const tr::Attachment a : {tr::Attachment::kSum, tr::Attachment::kNearestSegment}) {
    tr::SoftBodyParams params;
    params.attachment = a;
    const tr::SoftBody sb = tr::upper_body_soft_body({}, {}, params);
    const kin::Body& body = sb.body();
    double worst = 0.0;
    for (int trial = 0; trial < 6; ++trial) {
      const kin::BodyPose pose = random_pose(body, rng);
      const Posed p = place(sb, pose);
      const Eigen::Matrix3Xd X = points_near_skin(sb, p, 40, 0.03, rng);
      Eigen::VectorXd r(X.cols());
      Eigen::MatrixXd J(X.cols(), body.dof());
      sb.evaluate(p.data, X, r, J);
      const Eigen::MatrixXd Jfd = jl::testing::numerical_jacobian(
          [&](const Eigen::VectorXd& delta) {
            const Posed q = place(sb, kin::retract(body, pose, delta));
            Eigen::VectorXd out(X.cols());
            sb.residuals(q.data, X, out);
            return out;
          },
          Eigen::VectorXd::Zero(body.dof()));
      for (Eigen::Index i = 0; i < X.cols(); ++i) {
        const double err = (J.row(i) - Jfd.row(i)).cwiseAbs().maxCoeff() / std::max(1.0, J.row(i).cwiseAbs().maxCoeff());
        worst = std::max(worst, err);
        EXPECT_LT(err, 1e-6) << "point " << i << " trial " << trial << "\n J   " << J.row(i) << "\n Jfd " << Jfd.row(i);
        // The spatial gradient too.
        const Eigen::VectorXd gfd = jl::testing::numerical_gradient(
            [&](const Eigen::VectorXd& x) { return sb.distance(p.data, Vector3d(x)).distance; }, Eigen::VectorXd(X.col(i)));
        const Vector3d g = sb.distance(p.data, X.col(i)).gradient;
        EXPECT_LT((g - gfd).norm(), 1e-6 * std::max(1.0, g.norm())) << i;
      }
      EXPECT_GT(J.cwiseAbs().maxCoeff(), 1.0);  // not vacuous: points are moved by the body
    }
    std::printf("[ soft body ] %s: worst relative Jacobian error vs central differences %.2e\n",
                a == tr::Attachment::kSum ? "sum" : "nearest segment", worst);
  }
}

TEST(SoftBodyDistance, BulkEvaluationMatchesSinglePointsInBothLayouts) {
  const tr::SoftBody sb = tr::upper_body_soft_body();
  std::mt19937_64 rng(4);
  const Posed p = place(sb, random_pose(sb.body(), rng));
  const int m = 3000;
  Eigen::Matrix3Xd X = points_near_skin(sb, p, m - 100, 0.02, rng);
  X.conservativeResize(3, m);
  for (int i = m - 100; i < m; ++i) X.col(i) = p.data.centre[0] + random_vector(rng, 3.0);  // mostly far away
  Eigen::VectorXd r(m), r2(m), r3(m);
  Eigen::MatrixXd J = Eigen::MatrixXd::Constant(m, sb.body().dof(), 7.0);  // every entry must be written
  tr::RowMajorMatrixXd Jr = tr::RowMajorMatrixXd::Constant(m, sb.body().dof(), 7.0);
  sb.evaluate(p.data, X, r, J);
  sb.evaluate(p.data, X, r2, Jr);
  sb.residuals(p.data, X, r3);
  EXPECT_EQ((J - Jr).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((r - r2).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((r - r3).cwiseAbs().maxCoeff(), 0.0);
  for (int i = 0; i < m; i += 7) EXPECT_EQ(r[i], sb.distance(p.data, X.col(i)).distance);
  // The optional per-point gradients are distance()'s, and their norms the norms' output.
  Eigen::VectorXd norms;
  Eigen::Matrix3Xd gradients;
  sb.evaluate(p.data, X, r2, J, &norms, &gradients);
  ASSERT_EQ(gradients.cols(), m);
  for (int i = 0; i < m; i += 7) {
    EXPECT_EQ((gradients.col(i) - sb.distance(p.data, X.col(i)).gradient).norm(), 0.0) << i;
    EXPECT_EQ(norms[i], gradients.col(i).norm()) << i;
  }
  // A point no metaball reaches has D = L and a zero row.
  int far = 0;
  for (int i = 0; i < m; ++i)
    if (r[i] == sb.params().level) {
      ++far;
      EXPECT_EQ(J.row(i).norm(), 0.0);
    }
  EXPECT_GT(far, 10);
  // Rough timing (the benchmark is bench/'s): residuals + Jacobian for 3,000 points, the best of
  // 5 batches of 40 calls (the least disturbed by other processes).
  auto best_ms = [&](auto&& call) {
    double best = 1e300;
    for (int batch = 0; batch < 5; ++batch) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int k = 0; k < 40; ++k) call();
      best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / 40);
    }
    return best;
  };
  const double ms_row = best_ms([&] { sb.evaluate(p.data, X, r, Jr); });
  const double ms_col = best_ms([&] { sb.evaluate(p.data, X, r, J); });
  const double ms_res = best_ms([&] { sb.residuals(p.data, X, r); });
  std::printf("[ soft body ] %d points, %zu metaballs, %d DOF: residuals + Jacobian %.3f ms (row-major), %.3f ms (column-major); residuals %.3f ms\n",
              m, sb.metaballs().size(), sb.body().dof(), ms_row, ms_col, ms_res);
}

// segment_fields over two complementary sets of joints: the larger of their largest fields is the
// field residuals() uses under kNearestSegment (the same sums: equal but for contraction), the sum
// of their sums the one under kSum (up to rounding); an empty set gives zeros; wrong sizes are
// refused.
TEST(SoftBodyDistance, SegmentFieldsOfAPartitionGiveTheWholeField) {
  std::mt19937_64 rng(11);
  for (const tr::Attachment a : {tr::Attachment::kNearestSegment, tr::Attachment::kSum}) {
    tr::SoftBodyParams params;
    params.attachment = a;
    const tr::SoftBody sb = tr::upper_body_soft_body({}, {}, params);
    const Posed p = place(sb, random_pose(sb.body(), rng));
    const Eigen::Matrix3Xd X = points_near_skin(sb, p, 800, 0.03, rng);
    Eigen::VectorXd r(X.cols());
    sb.residuals(p.data, X, r);
    std::vector<char> even(static_cast<std::size_t>(sb.body().size())), odd(even.size()), none(even.size(), 0);
    for (std::size_t j = 0; j < even.size(); ++j) {
      even[j] = j % 2 == 0 ? 1 : 0;
      odd[j] = 1 - even[j];
    }
    Eigen::VectorXd l1(X.cols()), s1(X.cols()), l2(X.cols()), s2(X.cols());
    sb.segment_fields(p.data, X, even, l1, s1);
    sb.segment_fields(p.data, X, odd, l2, s2);
    int reached = 0;
    for (Eigen::Index i = 0; i < X.cols(); ++i) {
      if (a == tr::Attachment::kNearestSegment) {
        EXPECT_NEAR(sb.params().level - std::max(l1[i], l2[i]), r[i], 1e-14) << i;  // the same sums: equal but for contraction
      } else {
        EXPECT_NEAR(sb.params().level - (s1[i] + s2[i]), r[i], 1e-12) << i;
      }
      EXPECT_LE(l1[i], s1[i]);
      reached += l1[i] > 0.0 && l2[i] > 0.0 ? 1 : 0;
    }
    EXPECT_GT(reached, 20);  // both sets reach some points: the combination is exercised
    sb.segment_fields(p.data, X, none, l1, s1);
    EXPECT_EQ(l1.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(s1.cwiseAbs().maxCoeff(), 0.0);
    Eigen::VectorXd short_out(X.cols() - 1);
    EXPECT_THROW(sb.segment_fields(p.data, X, even, short_out, s1), jl::InvalidInputError);
    EXPECT_THROW(sb.segment_fields(p.data, X, std::vector<char>(3, 1), l1, s1), jl::InvalidInputError);
  }
}

TEST(SoftBodyDistance, UnchangedWhenPointsAndRootMoveRigidlyTogether) {
  const tr::SoftBody sb = tr::upper_body_soft_body();
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 10; ++trial) {
    const kin::BodyPose pose = random_pose(sb.body(), rng);
    const Quaterniond q = jl::testing::random_rotation(rng);
    const Vector3d t = random_vector(rng, 2.0);
    kin::BodyPose moved = pose;  // thorax offset is zero: origin = root translation
    moved.root_translation = q * pose.root_translation + t;
    moved.joints[0].rotation = q * pose.joints[0].rotation;
    const Posed a = place(sb, pose), b = place(sb, moved);
    const Eigen::Matrix3Xd X = points_near_skin(sb, a, 50, 0.05, rng);
    for (Eigen::Index i = 0; i < X.cols(); ++i) {
      const tr::PointDistance da = sb.distance(a.data, X.col(i));
      const tr::PointDistance db = sb.distance(b.data, q * Vector3d(X.col(i)) + t);
      EXPECT_NEAR(da.distance, db.distance, 1e-12);
      EXPECT_EQ(da.segment, db.segment);
      EXPECT_LT((q * da.gradient - db.gradient).norm(), 1e-9 * std::max(1.0, da.gradient.norm()));
    }
  }
}

TEST(SoftBodyDistance, LeftSideIsTheMirrorImageOfTheRightSide) {
  const tr::SoftBody sb = tr::upper_body_soft_body();
  const kin::Body& body = sb.body();
  std::mt19937_64 rng(17);
  for (int trial = 0; trial < 10; ++trial) {
    kin::BodyPose pose = random_pose(body, rng);
    pose.root_translation.setZero();
    pose.joints[0].rotation.setIdentity();
    pose.joints[static_cast<std::size_t>(body.index("neck"))].rotation = jl::rotation::exp({0.0, 0.0, 0.3});  // nodding is S-symmetric
    for (const char* part : {"shoulder", "elbow", "wrist"})
      pose.joints[static_cast<std::size_t>(body.index(std::string("left_") + part))] = pose.joints[static_cast<std::size_t>(body.index(std::string("right_") + part))];
    const Posed p = place(sb, pose);
    const Eigen::Matrix3Xd X = points_near_skin(sb, p, 50, 0.05, rng);
    for (Eigen::Index i = 0; i < X.cols(); ++i) {
      const tr::PointDistance d = sb.distance(p.data, X.col(i));
      const tr::PointDistance m = sb.distance(p.data, kS * X.col(i));
      EXPECT_NEAR(d.distance, m.distance, 1e-12);
      if (d.segment < 0) {  // reached by no metaball
        EXPECT_LT(m.segment, 0);
        continue;
      }
      std::string name = body.joint(d.segment).name;
      if (name.starts_with("right_")) name.replace(0, 6, "left_");
      else if (name.starts_with("left_")) name.replace(0, 5, "right_");
      EXPECT_EQ(body.joint(m.segment).name, name);
    }
  }
}

TEST(SoftBodyDistance, DefaultBodyCoversItsSegmentsAndNothingFarFromThem) {
  const kin::UpperBodyDimensions dims;
  const tr::UpperBodyShape shape;
  const tr::SoftBody sb = tr::upper_body_soft_body(dims, shape);
  const kin::Body& body = sb.body();
  const Posed p = place(sb, body.neutral_pose());
  auto D = [&](const Vector3d& x) { return sb.distance(p.data, x).distance; };
  auto at = [&](const std::string& joint, const Vector3d& local) { return p.kin.point(body.index(joint), local); };
  for (const char* side : {"right_", "left_"}) {
    const std::string s = side;
    for (const Vector3d& x : {at(s + "shoulder", {0, -0.15, 0}), at(s + "elbow", Vector3d::Zero()), at(s + "elbow", {0, -0.13, 0}),
                              at(s + "wrist", Vector3d::Zero()), at(s + "wrist", {0, -0.08, 0})})
      EXPECT_LT(D(x), 0.0) << s << " " << x.transpose();
    EXPECT_EQ(sb.distance(p.data, at(s + "elbow", {0, -0.13, 0})).segment, body.index(s + "elbow"));
  }
  // The skin radius at mid-forearm, with the forearm forward (away from the trunk), out along
  // ±z: between the wrist and the elbow radius, within the ~15 % bulge of two blended ellipsoids.
  kin::BodyPose flexed = body.neutral_pose();
  for (const char* e : {"right_elbow", "left_elbow"}) flexed.joints[static_cast<std::size_t>(body.index(e))].angles = {std::numbers::pi / 2, 0.0};
  const Posed f = place(sb, flexed);
  for (const double side : {1.0, -1.0}) {
    const Vector3d mid = f.kin.point(body.index(side > 0 ? "right_elbow" : "left_elbow"), {0, -0.13, 0});
    double lo = 0.0, hi = 0.2;
    for (int i = 0; i < 60; ++i) (sb.distance(f.data, mid + 0.5 * (lo + hi) * side * Vector3d::UnitZ()).distance < 0.0 ? lo : hi) = 0.5 * (lo + hi);
    EXPECT_GT(lo, shape.wrist_radius) << side;
    EXPECT_LT(lo, 1.15 * shape.elbow_radius) << side;
  }
  for (const char* joint : {"head", "pelvis", "neck"}) EXPECT_LT(D(at(joint, Vector3d::Zero())), 0.0) << joint;
  EXPECT_LT(D({-0.08, -0.25, 0.0}), 0.0);     // chest
  EXPECT_LT(D({-0.05, -0.65, 0.09}), 0.0);    // right thigh
  EXPECT_GT(D({0.25, -0.25, 0.0}), 0.0);      // in front of the chest
  EXPECT_GT(D({-0.05, -0.30, 0.40}), 0.0);    // beside the hanging right arm
  EXPECT_EQ(D({2.0, 0.0, 0.0}), sb.params().level);
}

TEST(SoftBodyRobust, WeightsAreMonotoneAndZeroBeyondTheCutOff) {
  for (const tr::RobustKernel k : {tr::RobustKernel::kLeastSquares, tr::RobustKernel::kHuber, tr::RobustKernel::kCauchy, tr::RobustKernel::kGemanMcClure}) {
    tr::RobustWeighting w;
    w.kernel = k;
    EXPECT_EQ(tr::robust_weight(0.0, w), 1.0);
    double previous = 1.0;
    for (double t = 0.0; t < w.cutoff; t += 0.005) {  // non-increasing in |r|, symmetric below the cut
      const double a = tr::robust_weight(t, w);
      EXPECT_LE(a, previous);
      EXPECT_EQ(a, tr::robust_weight(-t, w));
      EXPECT_GT(a, 0.0);
      previous = a;
    }
    EXPECT_EQ(tr::robust_weight(w.cutoff, w), 0.0);
    EXPECT_EQ(tr::robust_weight(0.5, w), 0.0);
    EXPECT_GT(tr::robust_weight(-2.0, w), 0.0);  // inside the body: never cut
    EXPECT_EQ(tr::robust_weight(std::nan(""), w), 0.0);
  }
  tr::RobustWeighting w;
  w.scale = 0.1;
  w.kernel = tr::RobustKernel::kHuber;
  EXPECT_DOUBLE_EQ(tr::robust_weight(0.2, w), 0.5);
  EXPECT_DOUBLE_EQ(tr::robust_weight(0.05, w), 1.0);
  w.kernel = tr::RobustKernel::kCauchy;
  EXPECT_DOUBLE_EQ(tr::robust_weight(0.1, w), 0.5);
  w.kernel = tr::RobustKernel::kGemanMcClure;
  EXPECT_DOUBLE_EQ(tr::robust_weight(-0.1, w), 0.25);
  Eigen::VectorXd r(3), out(3);
  r << 0.0, 0.1, 0.49;
  tr::robust_weights(r, w, out);
  EXPECT_DOUBLE_EQ(out[1], 0.25);
  EXPECT_EQ(out[2], 0.0);
  Eigen::VectorXd shorter(2);
  EXPECT_THROW(tr::robust_weights(r, w, shorter), jl::InvalidInputError);
  w.scale = 0.0;
  EXPECT_THROW((void)tr::robust_weight(0.1, w), jl::InvalidInputError);
}

TEST(SoftBodyField, InvalidInputThrowsInsteadOfAborting) {
  const kin::Body body = kin::upper_body();
  EXPECT_THROW(tr::SoftBody(body, {}), jl::InvalidInputError);
  tr::Metaball m;
  m.joint = 99;
  EXPECT_THROW(tr::SoftBody(body, {m}), jl::InvalidInputError);
  m.joint = 0;
  m.semi_axes.y() = 0.0;
  EXPECT_THROW(tr::SoftBody(body, {m}), jl::InvalidInputError);
  m.semi_axes.y() = 0.05;
  m.centre.x() = std::nan("");
  EXPECT_THROW(tr::SoftBody(body, {m}), jl::InvalidInputError);
  m.centre.x() = 0.0;
  tr::SoftBodyParams params;
  params.level = 1.0;
  EXPECT_THROW(tr::SoftBody(body, {m}, params), jl::InvalidInputError);
  params.level = 0.5;
  params.support = 1.2;  // (1 − ½) 1.44 < 1: the cut field could not reach L
  EXPECT_THROW(tr::SoftBody(body, {m}, params), jl::InvalidInputError);
  tr::UpperBodyShape shape;
  shape.hand_half_width = -0.01;
  EXPECT_THROW((void)tr::upper_body_soft_body({}, shape), jl::InvalidInputError);

  const tr::SoftBody sb = tr::upper_body_soft_body();
  const Posed p = place(sb, sb.body().neutral_pose());
  Eigen::Matrix3Xd X = Eigen::Matrix3Xd::Zero(3, 4);
  Eigen::VectorXd r(4), r3(3);
  Eigen::MatrixXd J(4, sb.body().dof()), Jbad(4, 5);
  EXPECT_THROW(sb.evaluate(p.data, X, r3, J), jl::InvalidInputError);
  EXPECT_THROW(sb.evaluate(p.data, X, r, Jbad), jl::InvalidInputError);
  EXPECT_THROW(sb.residuals(p.data, X, r3), jl::InvalidInputError);
  kin::JointSpec only;
  only.name = "only";
  only.type = kin::JointType::kFixed;
  const kin::Body tiny({only});
  kin::BodyData other;
  kin::forward_kinematics(tiny, tiny.neutral_pose(), other);
  tr::SoftBodyData d;
  EXPECT_THROW(sb.prepare(other, d), jl::InvalidInputError);
  EXPECT_THROW((void)sb.distance(tr::SoftBodyData{}, Vector3d::Zero()), jl::InvalidInputError);
}

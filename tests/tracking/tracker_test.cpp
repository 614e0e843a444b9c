#include "jointlimits/tracking/tracker.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "jointlimits/core/error.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/testing/models.hpp"

namespace jl = jointlimits;
namespace jk = jointlimits::kinematics;
namespace jt = jointlimits::tracking;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::shared_ptr<const jl::limits::JointLimitModel> arm_model() { return jl::testing::synthetic_arm_model(); }

// Elbow and wrist positions (both arms) at a pose.
std::vector<Eigen::Vector3d> arm_points(const jk::Body& body, const jk::BodyPose& pose) {
  jk::BodyData kin;
  jk::forward_kinematics(body, pose, kin);
  std::vector<Eigen::Vector3d> out;
  for (const char* name : {"right_elbow", "right_wrist", "left_elbow", "left_wrist"}) {
    out.push_back(kin.frames[static_cast<std::size_t>(body.index(name))].origin);
  }
  return out;
}

double worst_error(const jk::Body& body, const jk::BodyPose& a, const jk::BodyPose& b) {
  const auto pa = arm_points(body, a), pb = arm_points(body, b);
  double worst = 0.0;
  for (std::size_t i = 0; i < pa.size(); ++i) worst = std::max(worst, (pa[i] - pb[i]).norm());
  return worst;
}

jk::JointState& state(const jk::Body& body, jk::BodyPose& pose, const char* joint) {
  return pose.joints[static_cast<std::size_t>(body.index(joint))];
}

// A valid pose of both arms from the synthetic subject, the body 2 m in front of the origin.
jk::BodyPose valid_pose(const jk::Body& body, std::uint64_t seed) {
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(seed);
  jk::BodyPose pose = body.neutral_pose();
  pose.root_translation = Eigen::Vector3d(0.1, 1.3, 2.0);
  for (const char* side : {"right", "left"}) {
    jl::synthetic::ArmPose a = arm.sample_valid(rng);
    // Away from a straight arm, where elbow and twist are hard to see in any data.
    while (a.elbow[0] < 40.0 * kDeg || a.elbow[0] > 120.0 * kDeg) a = arm.sample_valid(rng);
    state(body, pose, (std::string(side) + "_shoulder").c_str()).rotation = a.shoulder;
    state(body, pose, (std::string(side) + "_elbow").c_str()).angles = a.elbow;
  }
  return pose;
}

jk::BodyPose perturbed(const jk::Body& body, const jk::BodyPose& pose, double angle, double shift, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Eigen::VectorXd delta(body.dof());
  for (int k = 0; k < body.dof(); ++k) delta[k] = jl::random::uniform(rng, -1.0, 1.0);
  for (int j = 0; j < body.size(); ++j) {
    const int o = body.tangent_offset(j);
    const double scale = body.joint(j).type == jk::JointType::kFree ? 0.0 : angle;
    delta.segment(o, body.joint_dof(j)) *= scale;
  }
  delta.head<3>() = shift * delta.head<3>().normalized();
  delta.segment<3>(3) *= 0.0;
  return jk::retract(body, pose, delta);
}

// `pose` with every invalid arm projected onto its limit (a valid pose with a limit active): a
// tracker that takes no step projects its start (TrackerParams::project_start).
jk::BodyPose projected_onto_limits(const std::shared_ptr<const jl::limits::JointLimitModel>& model, const jk::BodyPose& pose) {
  jt::TrackerParams p;
  p.max_iterations = 0;
  p.refit_iterations = 0;
  const jt::Tracker projector(jt::upper_body_soft_body(), model, p);
  return projector.fit(pose, Eigen::Matrix3Xd::Zero(3, 0)).pose;
}

// The unconstrained tracker with a generous iteration budget (the tests start far from the truth).
jt::TrackerParams unconstrained() {
  jt::TrackerParams p;
  p.enforce_limits = false;
  p.max_iterations = 30;
  return p;
}

TEST(Tracker, RecoversAPerturbedPoseFromItsOwnSkin) {
  const jt::Tracker tracker(jt::upper_body_soft_body(), nullptr, unconstrained());
  const jk::Body& body = tracker.body();
  const jk::BodyPose truth = valid_pose(body, 3);
  const Eigen::Matrix3Xd points = jt::skin_points(tracker.soft_body(), truth, 3000, 4);
  const jk::BodyPose start = perturbed(body, truth, 6.0 * kDeg, 0.02, 5);
  ASSERT_GT(worst_error(body, start, truth), 0.03);
  const jt::FrameFit fit = tracker.fit(start, points);
  EXPECT_GT(fit.iterations, 0);
  EXPECT_LT(worst_error(body, fit.pose, truth), 0.01);
  // Thin parts (hands) may keep a few points beyond the robust cut-off.
  EXPECT_GT(fit.inliers, 2940);
  EXPECT_LT(fit.mean_abs_distance, 0.02);
  EXPECT_TRUE(fit.valid);  // no model: nothing to violate
  EXPECT_TRUE(fit.margins.empty());
}

TEST(Tracker, OutliersFarFromTheBodyDoNotMoveIt) {
  const jt::Tracker tracker(jt::upper_body_soft_body(), nullptr, unconstrained());
  const jk::Body& body = tracker.body();
  const jk::BodyPose truth = valid_pose(body, 6);
  Eigen::Matrix3Xd points(3, 3300);
  points.leftCols(3000) = jt::skin_points(tracker.soft_body(), truth, 3000, 7);
  std::mt19937_64 rng(8);
  for (int i = 3000; i < 3300; ++i) {
    // A wall of clutter 0.6 m behind the body.
    points.col(i) = truth.root_translation + Eigen::Vector3d(-0.6, jl::random::uniform(rng, -1.0, 0.5), jl::random::uniform(rng, -1.0, 1.0));
  }
  const jt::FrameFit fit = tracker.fit(truth, points);
  EXPECT_LT(worst_error(body, fit.pose, truth), 0.005);
  EXPECT_EQ(fit.inliers, 3000);
}

// Stereo points are off along their viewing rays (σ_Z ≈ 2 cm at 2.5 m for the benchmark's rig).
// Weighting them by that noise (TrackerParams::depth_noise) keeps a fit that starts at the truth
// nearer to it than weighting them alike, which lets the noisy points on skin facing the camera
// push the limbs along the rays.
TEST(Tracker, DepthNoiseWeightsKeepTheFitNearerTheTruth) {
  const jt::SoftBody soft = jt::upper_body_soft_body();
  const jk::Body& body = soft.body();
  double with_noise_model = 0.0, alike = 0.0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const jk::BodyPose truth = valid_pose(body, 20 + seed);
    jt::DepthNoise rig;
    rig.centre = truth.root_translation + Eigen::Vector3d(2.5, 0.0, 0.0);  // the body faces +x
    rig.axis = -Eigen::Vector3d::UnitX();
    // The skin seen from the camera (the side facing it; occlusion ignored), each point moved
    // along its ray by the rig's depth noise.
    const Eigen::Matrix3Xd skin = jt::skin_points(soft, truth, 8000, 30 + seed);
    jk::BodyData kin;
    jt::SoftBodyData data;
    jk::forward_kinematics(body, truth, kin);
    soft.prepare(kin, data);
    std::mt19937_64 rng(40 + seed);
    std::normal_distribution<double> gauss(0.0, 1.0);
    Eigen::Matrix3Xd points(3, skin.cols());
    Eigen::Index kept = 0;
    for (Eigen::Index i = 0; i < skin.cols(); ++i) {
      const Eigen::Vector3d x = skin.col(i);
      const Eigen::Vector3d ray = (x - rig.centre).normalized();
      if (soft.distance(data, x).gradient.dot(ray) >= 0.0) continue;  // faces away
      const double depth = (x - rig.centre).dot(rig.axis);
      const double sigma_z = depth * depth * rig.sigma_d_px / (rig.focal_px * rig.baseline_m);
      points.col(kept++) = x + sigma_z * gauss(rng) * ray;
    }
    points.conservativeResize(3, kept);
    ASSERT_GT(kept, 2500);
    jt::TrackerParams p = unconstrained();
    const jt::Tracker plain(soft, nullptr, p);
    p.depth_noise = rig;
    const jt::Tracker weighted(soft, nullptr, p);
    const double e_weighted = worst_error(body, weighted.fit(truth, points).pose, truth);
    const double e_plain = worst_error(body, plain.fit(truth, points).pose, truth);
    std::printf("[ depth noise ] seed %d: worst arm joint %.1f mm weighted by the rig's noise, %.1f mm alike\n", static_cast<int>(seed),
                1e3 * e_weighted, 1e3 * e_plain);
    with_noise_model += e_weighted;
    alike += e_plain;
  }
  EXPECT_LT(with_noise_model, 0.8 * alike);
}

// The paper's point in miniature: data of an impossible arm (the elbow bent backwards). The
// unconstrained tracker follows the data into the impossible pose; the constrained one stays valid.
TEST(Tracker, LimitsKeepTheFitValidOnImpossibleData) {
  const auto model = arm_model();
  const jt::TrackerParams free_params = unconstrained();
  jt::TrackerParams limited_params = free_params;
  limited_params.enforce_limits = true;
  const jt::Tracker free(jt::upper_body_soft_body(), model, free_params);
  const jt::Tracker limited(jt::upper_body_soft_body(), model, limited_params);
  const jk::Body& body = free.body();
  ASSERT_EQ(free.limited_joints().size(), 4u);  // both shoulders and elbows
  jk::BodyPose start = valid_pose(body, 9);
  state(body, start, "right_elbow").angles[0] = 15.0 * kDeg;
  ASSERT_TRUE(free.valid(start));
  // The data: the right elbow hyper-extended by 25°.
  jk::BodyPose impossible = start;
  state(body, impossible, "right_elbow").angles[0] = -25.0 * kDeg;
  ASSERT_FALSE(free.valid(impossible));
  const Eigen::Matrix3Xd points = jt::skin_points(free.soft_body(), impossible, 3000, 10);

  const jt::FrameFit f = free.fit(start, points);
  EXPECT_FALSE(f.valid);
  EXPECT_LT(f.pose.joints[static_cast<std::size_t>(body.index("right_elbow"))].angles[0], -15.0 * kDeg);

  const jt::FrameFit c = limited.fit(start, points);
  EXPECT_TRUE(c.valid);
  for (double g : c.margins) EXPECT_GE(g, 0.0);
  // The left arm saw consistent data: it stays where it was.
  const auto pc = arm_points(body, c.pose), ps = arm_points(body, start);
  EXPECT_LT((pc[2] - ps[2]).norm(), 0.01);
  EXPECT_LT((pc[3] - ps[3]).norm(), 0.01);
}

// A frame that ends invalid is projected; the refit steps after it pull the pose towards the data
// again without leaving the valid set.
TEST(Tracker, RefitAfterAProjectionStaysValidAndFitsBetter) {
  const auto model = arm_model();
  jt::TrackerParams projected_only = unconstrained();
  projected_only.enforce_limits = true;
  projected_only.max_iterations = 1;  // too few to reach the valid set by steps
  projected_only.refit_iterations = 0;
  projected_only.project_start = false;  // start from the invalid pose itself, so that the end is projected
  jt::TrackerParams refitted = projected_only;
  refitted.refit_iterations = 6;
  const jt::Tracker a(jt::upper_body_soft_body(), model, projected_only);
  const jt::Tracker b(jt::upper_body_soft_body(), model, refitted);
  const jk::Body& body = a.body();
  int compared = 0;
  for (std::uint64_t seed = 21; seed <= 26; ++seed) {
    jk::BodyPose impossible = valid_pose(body, seed);
    state(body, impossible, "right_elbow").angles[0] = -30.0 * kDeg;  // hyper-extended
    ASSERT_FALSE(a.valid(impossible));
    const Eigen::Matrix3Xd points = jt::skin_points(a.soft_body(), impossible, 2000, seed);
    const jt::FrameFit fa = a.fit(impossible, points);
    const jt::FrameFit fb = b.fit(impossible, points);
    EXPECT_TRUE(fa.valid) << seed;
    EXPECT_TRUE(fb.valid) << seed;
    for (double g : fb.margins) EXPECT_GE(g, 0.0) << seed;
    if (!fa.projected) continue;
    ++compared;
    EXPECT_TRUE(fb.projected) << seed;
    EXPECT_GT(fb.iterations, fa.iterations) << seed;
    // Closer to the arm that made the data (the nearest valid one is 30° of elbow away), and
    // more points explained. (The costs are not comparable: each is weighted at its own pose.)
    EXPECT_LT(worst_error(body, fb.pose, impossible), worst_error(body, fa.pose, impossible) - 0.003) << seed;
    EXPECT_GE(fb.inliers, fa.inliers) << seed;
  }
  EXPECT_GE(compared, 3);  // the case is exercised
}

// Data of an impossible arm whose nearest valid pose lies elsewhere on the boundary than the
// start: the fit must slide along the curved limit. A step along it leaves the valid set by a
// second-order amount that halving only shrinks, so without the line search's correction every
// trial is refused and the fit stalls near the start.
TEST(Tracker, LineSearchCorrectionSlidesAlongACurvedLimit) {
  const auto model = arm_model();
  jt::TrackerParams corrected = unconstrained();
  corrected.enforce_limits = true;
  corrected.project_invalid = false;  // judge the steps alone
  jt::TrackerParams uncorrected = corrected;
  uncorrected.limit_corrections = 0;
  const jt::Tracker a(jt::upper_body_soft_body(), model, corrected);
  const jt::Tracker b(jt::upper_body_soft_body(), model, uncorrected);
  const jk::Body& body = a.body();
  int closer = 0, cases = 0;
  for (std::uint64_t seed = 31; seed <= 38; ++seed) {
    jk::BodyPose start = valid_pose(body, seed);
    state(body, start, "right_elbow").angles[0] = -30.0 * kDeg;
    jk::BodyPose target = start;
    state(body, target, "right_elbow").angles[1] += 50.0 * kDeg;
    state(body, target, "right_shoulder").rotation =
        state(body, target, "right_shoulder").rotation * Eigen::Quaterniond(Eigen::AngleAxisd(20.0 * kDeg, Eigen::Vector3d::UnitY()));
    // The start: the invalid arm projected onto the boundary (a valid pose, a limit active).
    const jk::BodyPose boundary = projected_onto_limits(model, start);
    if (!a.valid(boundary)) continue;
    const Eigen::Matrix3Xd points = jt::skin_points(a.soft_body(), target, 2000, seed);
    const jt::FrameFit fa = a.fit(boundary, points);
    const jt::FrameFit fb = b.fit(boundary, points);
    ++cases;
    EXPECT_TRUE(fa.valid) << seed;
    EXPECT_TRUE(fb.valid) << seed;
    const double ea = worst_error(body, fa.pose, target), eb = worst_error(body, fb.pose, target);
    closer += ea < eb - 0.003 ? 1 : 0;
    EXPECT_LT(ea, eb + 0.003) << seed;
  }
  EXPECT_GE(cases, 6);
  EXPECT_GE(closer, cases / 2);
}

// An invalid start (a prediction past a limit) is projected before the first step; the steps then
// keep the pose valid, so the end needs no projection. Without it, the end is projected.
TEST(Tracker, AnInvalidStartIsProjectedAndTheFitStaysValid) {
  const auto model = arm_model();
  jt::TrackerParams with = unconstrained();
  with.enforce_limits = true;
  jt::TrackerParams without = with;
  without.project_start = false;
  without.max_iterations = 1;  // too few to reach the valid set by steps
  without.refit_iterations = 0;
  const jt::Tracker a(jt::upper_body_soft_body(), model, with);
  const jt::Tracker b(jt::upper_body_soft_body(), model, without);
  const jk::Body& body = a.body();
  int cases = 0, ended_projected = 0;
  for (std::uint64_t seed = 41; seed <= 46; ++seed) {
    // The truth: a straight right elbow on the limit (a hyper-extended arm projected onto it).
    jk::BodyPose impossible = valid_pose(body, seed);
    state(body, impossible, "right_elbow").angles[0] = -30.0 * kDeg;
    const jk::BodyPose truth = projected_onto_limits(model, impossible);
    if (!a.valid(truth)) continue;
    // The start: 10° further, past the limit.
    jk::BodyPose start = truth;
    state(body, start, "right_elbow").angles[0] -= 10.0 * kDeg;
    if (a.valid(start)) continue;
    ++cases;
    const Eigen::Matrix3Xd points = jt::skin_points(a.soft_body(), truth, 2000, seed);
    const jt::FrameFit fa = a.fit(start, points);
    EXPECT_TRUE(fa.start_projected) << seed;
    EXPECT_FALSE(fa.projected) << seed;
    EXPECT_TRUE(fa.valid) << seed;
    EXPECT_LT(worst_error(body, fa.pose, truth), 0.02) << seed;  // the data is valid: reached
    const jt::FrameFit fb = b.fit(start, points);
    EXPECT_FALSE(fb.start_projected) << seed;
    ended_projected += fb.projected ? 1 : 0;  // one step rarely reaches the valid set
    EXPECT_TRUE(fb.valid) << seed;
    // From a valid pose nothing is projected.
    const jt::FrameFit fc = a.fit(truth, points);
    EXPECT_FALSE(fc.start_projected) << seed;
    EXPECT_FALSE(fc.projected) << seed;
    EXPECT_TRUE(fc.valid) << seed;
  }
  EXPECT_GE(cases, 4);
  EXPECT_GE(ended_projected, cases / 2);
}

TEST(Tracker, RejectsMismatchedJointsAndParameters) {
  jt::TrackerParams bad;
  bad.max_iterations = -1;
  EXPECT_THROW(jt::Tracker(jt::upper_body_soft_body(), nullptr, bad), jl::InvalidInputError);
  jt::TrackerParams bad_corrections;
  bad_corrections.limit_corrections = -1;
  EXPECT_THROW(jt::Tracker(jt::upper_body_soft_body(), nullptr, bad_corrections), jl::InvalidInputError);
  for (int k = 0; k < 4; ++k) {
    jt::TrackerParams bad_rig;
    bad_rig.depth_noise = jt::DepthNoise{};
    if (k == 0) bad_rig.depth_noise->axis.setZero();
    if (k == 1) bad_rig.depth_noise->baseline_m = 0.0;
    if (k == 2) bad_rig.depth_noise->surface_sigma = -0.01;
    if (k == 3) bad_rig.depth_noise->centre.x() = std::nan("");
    EXPECT_THROW(jt::Tracker(jt::upper_body_soft_body(), nullptr, bad_rig), jl::InvalidInputError) << k;
  }
  const jt::Tracker tracker(jt::upper_body_soft_body(), arm_model());
  jk::BodyPose wrong = tracker.body().neutral_pose();
  wrong.joints.pop_back();
  EXPECT_THROW((void)tracker.fit(wrong, Eigen::Matrix3Xd::Zero(3, 10)), jl::InvalidInputError);
}

}  // namespace

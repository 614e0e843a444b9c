// Tests of the trunk fit (tracking/shape_fit.hpp): it recovers a trunk displaced and resized
// from the default, leaves the other metaballs alone, and refuses bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "jointlimits/core/error.hpp"
#include "jointlimits/kinematics/body.hpp"
#include "jointlimits/tracking/shape_fit.hpp"
#include "jointlimits/tracking/soft_body.hpp"

namespace jl = jointlimits;
namespace kin = jl::kinematics;
namespace tr = jl::tracking;

namespace {

tr::SoftBody default_body() {
  tr::SoftBodyParams p;
  p.attachment = tr::Attachment::kNearestSegment;
  return tr::upper_body_soft_body({}, {}, p);
}

// Arms raised sideways (away from the trunk), everything else at rest.
kin::BodyPose arms_out(const kin::Body& body) {
  kin::BodyPose pose = body.neutral_pose();
  const Eigen::Quaterniond out(Eigen::AngleAxisd(-80.0 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX()));  // the right arm out to the right (the left mirrored)
  for (const char* s : {"right_shoulder", "left_shoulder"}) pose.joints[static_cast<std::size_t>(body.index(s))].rotation = out;
  pose.root_translation = Eigen::Vector3d(0.1, 1.3, -0.2);
  return pose;
}

}  // namespace

TEST(TrunkFit, RecoversADisplacedAndResizedTrunk) {
  const tr::SoftBody start = default_body();
  // The "subject": the upper chest 3 cm further forward, the lower chest 2 cm forward, 1 cm
  // lower and 15 % deeper; the arms and head as in the default.
  std::vector<tr::Metaball> mb = start.metaballs();
  const tr::TrunkFit probe = tr::fit_trunk(start, arms_out(start.body()), Eigen::Matrix3Xd(3, 0));
  ASSERT_GE(probe.metaballs.size(), 3u);
  const int upper = probe.metaballs[0], lower = probe.metaballs[1];
  mb[static_cast<std::size_t>(upper)].centre += Eigen::Vector3d(0.03, 0.0, 0.0);
  mb[static_cast<std::size_t>(lower)].centre += Eigen::Vector3d(0.02, -0.01, 0.0);
  mb[static_cast<std::size_t>(lower)].semi_axes.x() *= 1.15;
  const tr::SoftBody subject(start.body(), mb, start.params());
  const kin::BodyPose pose = arms_out(start.body());
  const Eigen::Matrix3Xd points = tr::skin_points(subject, pose, 3000, 7);

  // A non-finite point among them changes nothing.
  Eigen::Matrix3Xd with_nan(3, points.cols() + 1);
  with_nan << points, Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const tr::TrunkFit fit = tr::fit_trunk(start, pose, with_nan);
  EXPECT_EQ(fit.shift, tr::fit_trunk(start, pose, points).shift);
  EXPECT_GT(fit.points, 1000);
  EXPECT_GT(fit.iterations, 0);
  EXPECT_LT(fit.cost_after, 0.2 * fit.cost_before);
  auto shift_of = [&](int metaball) {
    for (std::size_t k = 0; k < fit.metaballs.size(); ++k)
      if (fit.metaballs[k] == metaball) return fit.shift[k];
    ADD_FAILURE() << "metaball " << metaball << " not fitted";
    return Eigen::Vector3d(Eigen::Vector3d::Zero());
  };
  EXPECT_LT((shift_of(upper) - Eigen::Vector3d(0.03, 0.0, 0.0)).norm(), 0.006);
  EXPECT_LT((shift_of(lower) - Eigen::Vector3d(0.02, -0.01, 0.0)).norm(), 0.006);
  EXPECT_NEAR(fit.scale[1].x(), 1.15, 0.03);
  // Only trunk metaballs (on the thorax and the fixed pelvis) move.
  const kin::Body& body = start.body();
  for (std::size_t i = 0; i < mb.size(); ++i) {
    const int j = start.metaballs()[i].joint;
    const bool trunk = j == 0 || (body.joint(j).type == kin::JointType::kFixed && body.parent(j) == 0);
    if (trunk) continue;
    EXPECT_EQ(fit.body.metaballs()[i].centre, start.metaballs()[i].centre) << "metaball " << i;
    EXPECT_EQ(fit.body.metaballs()[i].semi_axes, start.metaballs()[i].semi_axes) << "metaball " << i;
  }
}

TEST(TrunkFit, NoTrunkPointsLeaveTheBodyAndBadInputIsRefused) {
  const tr::SoftBody start = default_body();
  const kin::BodyPose pose = arms_out(start.body());
  Eigen::Matrix3Xd far(3, 10);
  far.setConstant(50.0);  // nowhere near the body
  const tr::TrunkFit none = tr::fit_trunk(start, pose, far);
  EXPECT_EQ(none.points, 0);
  EXPECT_EQ(none.iterations, 0);
  for (std::size_t i = 0; i < start.metaballs().size(); ++i) EXPECT_EQ(none.body.metaballs()[i].centre, start.metaballs()[i].centre);
  tr::TrunkFitParams bad;
  bad.regularisation = 0.0;
  EXPECT_THROW((void)tr::fit_trunk(start, pose, far, bad), jl::InvalidInputError);
  bad = {};
  bad.min_gradient = std::numeric_limits<double>::infinity();
  EXPECT_THROW((void)tr::fit_trunk(start, pose, far, bad), jl::InvalidInputError);
  bad = {};
  bad.robust.scale = -1.0;
  EXPECT_THROW((void)tr::fit_trunk(start, pose, far, bad), jl::InvalidInputError);
  bad = {};
  bad.max_iterations = -1;
  EXPECT_THROW((void)tr::fit_trunk(start, pose, far, bad), jl::InvalidInputError);
  kin::BodyPose wrong = pose;
  wrong.joints.pop_back();
  EXPECT_THROW((void)tr::fit_trunk(start, wrong, far), jl::InvalidInputError);
  // A body without a trunk metaball has nothing to fit.
  std::vector<tr::Metaball> limbs;
  for (const tr::Metaball& m : start.metaballs())
    if (m.joint != 0 && start.body().joint(m.joint).type != kin::JointType::kFixed) limbs.push_back(m);
  const tr::SoftBody no_trunk(start.body(), limbs, start.params());
  EXPECT_THROW((void)tr::fit_trunk(no_trunk, pose, far), jl::InvalidInputError);
}

// Tests of the skeleton-file arm extraction's functional elbow hinge (capture/skeleton_arm.hpp):
// the humerus's twist is fixed by the plane the forearm sweeps, so an elbow joint that also
// carries the forearm's twist leaves no off-plane residual.
#include <gtest/gtest.h>

#include <cmath>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "jointlimits/capture/skeleton_arm.hpp"
#include "jointlimits/io/bvh.hpp"
#include "jointlimits/testing/data.hpp"
#include "support/bandai_bvh.hpp"

namespace jl = jointlimits;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A Bandai-Namco-like upper body without legs (support/bandai_bvh.hpp), its forearms' channels
// "Yrotation Xrotation Zrotation". The right elbow joint turns by Ry(flexion) · Rx(twist):
// flexion about the hinge, then the forearm's own twist about its bone, coupled to the flexion
// (twist = 0.6 · flexion − 20°, as when a forearm pronates while it flexes). The rotation's principal axis is
// then tilted away from the hinge by about 30°; the forearm still sweeps the hinge's plane.
std::string twisting_elbow_bvh(const std::vector<double>& flexion_deg) {
  std::ostringstream h;
  h << jointlimits::test_support::bandai_hierarchy("Yrotation Xrotation Zrotation", false);
  h << "MOTION\nFrames: " << flexion_deg.size() << "\nFrame Time: 0.0333333333333\n";
  h << std::fixed << std::setprecision(6);
  for (std::size_t f = 0; f < flexion_deg.size(); ++f) {
    const double flex = flexion_deg[f], twist = 0.6 * flex - 20.0;
    std::vector<double> v{0.0, 95.0, 0.0, 0.0, 0.0, 0.0};
    v.insert(v.end(), 12, 0.0);  // Spine, Chest, Neck, Head
    // Left: Shoulder, UpperArm (lowered 50°), LowerArm (a plain hinge), Hand.
    for (double x : {0.0, 0.0, 0.0, -50.0, 0.0, 0.0, -flex, 0.0, 0.0, 0.0, 0.0, 0.0}) v.push_back(x);
    // Right: the LowerArm channels are Yrotation Xrotation Zrotation.
    for (double x : {0.0, 0.0, 0.0, 50.0, 0.0, 0.0, flex, twist, 0.0, 0.0, 0.0, 0.0}) v.push_back(x);
    for (std::size_t i = 0; i < v.size(); ++i) h << (i ? " " : "") << v[i];
    h << "\n";
  }
  return h.str();
}

}  // namespace

TEST(SkeletonArm, TheForearmsPlaneFixesTheHingeWhenTheElbowJointAlsoTwists) {
  std::vector<double> flexion;
  for (int f = 0; f < 120; ++f) flexion.push_back(70.0 + 40.0 * std::sin(2.0 * std::numbers::pi * f / 60.0));
  const jl::io::SkeletonMotion m = jl::io::parse_bvh(twisting_elbow_bvh(flexion), "twisting_elbow.bvh");
  const auto map = jl::capture::SkeletonMap::detect(m);
  ASSERT_TRUE(map.has_value());
  for (const auto side : {jl::capture::Side::kRight, jl::capture::Side::kLeft}) {
    const jl::capture::ArmExtraction arm = jl::capture::extract_arm(m, side, *map);
    EXPECT_TRUE(arm.report.hinge_calibrated);
    // The forearm stays in the humerus's flexion plane: no carrying angle left over.
    EXPECT_LT(arm.report.elbow_residual_max_deg, 0.05) << "side " << static_cast<int>(side);
    // The flexion is the hinge angle itself (the rest pose is straight).
    const Eigen::MatrixXd& elbow = arm.table.joints[1].values;
    for (Eigen::Index f = 0; f < elbow.cols(); ++f) {
      ASSERT_NEAR(elbow(0, f), flexion[static_cast<std::size_t>(f)] * kDeg, 0.05 * kDeg) << "side " << static_cast<int>(side) << " frame " << f;
    }
  }
  // The right forearm's twist follows the coupled twist, 0.6 per unit of flexion (its sign
  // depends on the side's pronation convention, so only the magnitude is checked), up to the rest
  // pose's zero.
  const jl::capture::ArmExtraction right = jl::capture::extract_arm(m, jl::capture::Side::kRight, *map);
  const Eigen::MatrixXd& elbow = right.table.joints[1].values;
  const double slope = (elbow(1, 15) - elbow(1, 45)) / ((flexion[15] - flexion[45]) * kDeg);
  EXPECT_NEAR(std::abs(slope), 0.6, 0.01);
}

// On real skeletons whose elbow joints carry part of the forearm's twist (Bandai Namco): the
// principal-axis hinge left 10–26° RMS out of the flexion plane on these clips; the plane
// leaves under 1°.
TEST(SkeletonArm, RealElbowsStayInTheirFlexionPlane) {
  const char* clips[] = {"bvh/bandai-namco/dataset-1_slash_normal_002.bvh", "bvh/bandai-namco/dataset-2_wave-both-hands_normal_003.bvh"};
  for (const char* clip : clips) {
    const auto path = jl::testing::data_file(clip);
    if (!path) GTEST_SKIP() << "shared data not available";
    const jl::io::SkeletonMotion m = jl::io::read_bvh(path->string());
    const auto map = jl::capture::SkeletonMap::detect(m);
    ASSERT_TRUE(map.has_value());
    for (const auto side : {jl::capture::Side::kRight, jl::capture::Side::kLeft}) {
      const jl::capture::ArmExtraction arm = jl::capture::extract_arm(m, side, *map);
      EXPECT_TRUE(arm.report.hinge_calibrated) << clip;
      EXPECT_LT(arm.report.elbow_residual_rms_deg, 1.0) << clip << " side " << static_cast<int>(side);
    }
  }
}

#include "jointlimits/tracking/subject.hpp"

#include <algorithm>
#include <cmath>

#include "jointlimits/capture/arm.hpp"
#include "jointlimits/capture/skeleton_joints.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::tracking {
using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

std::array<Vector3d, 4> scored_joints(const kinematics::Body& body, const kinematics::BodyPose& pose) {
  kinematics::BodyData kin;
  kinematics::forward_kinematics(body, pose, kin);
  std::array<Vector3d, 4> out;
  for (std::size_t k = 0; k < kScoredJoints.size(); ++k) {
    out[k] = kin.frames[static_cast<std::size_t>(body.index(kScoredJoints[k]))].origin;
  }
  return out;
}

SubjectMotion subject_motion(const io::SkeletonMotion& s, const capture::SkeletonMap& map) {
  if (s.frames() < 1) throw InvalidInputError(s.source + ": the skeleton has no frame");
  const capture::ThoraxCalibration thorax = capture::thorax_calibration(s, map, capture::rest_pose(s));
  const std::size_t th = map.index(s, map.thorax);
  const std::array<std::size_t, 4> scored{map.index(s, map.right.elbow), map.index(s, map.right.wrist),
                                          map.index(s, map.left.elbow), map.index(s, map.left.wrist)};

  SubjectMotion out;
  kinematics::UpperBodyDimensions& d = out.dimensions;
  // Rest poses need not be anatomical (Bandai Namco's has every bone along x), so the body is
  // measured on the motion itself: distances between joints (constant along rigid chains) and
  // positions in the thorax frame (relative to the thorax joint), averaged over the frames.
  const std::size_t hr = map.index(s, map.right.humerus), hl = map.index(s, map.left.humerus);
  const std::size_t neck = map.index(s, map.neck);
  const auto legs_r = capture::leg_joints(map, capture::Side::kRight), legs_l = capture::leg_joints(map, capture::Side::kLeft);
  const bool hips = !legs_r.empty() && !legs_l.empty() && s.find(legs_r[0].skeleton_joint) >= 0 && s.find(legs_l[0].skeleton_joint) >= 0;
  const std::size_t pr = hips ? map.index(s, legs_r[0].skeleton_joint) : 0, pl = hips ? map.index(s, legs_l[0].skeleton_joint) : 0;
  const int head = map.head.empty() ? -1 : s.find(map.head);
  const auto frames = static_cast<std::size_t>(s.frames());
  std::vector<Matrix3d> R_WT(frames);
  std::vector<Eigen::Matrix3Xd> positions(frames);
  Vector3d mid_T = Vector3d::Zero(), neck_T = Vector3d::Zero(), pelvis_T = Vector3d::Zero(), head_T = Vector3d::Zero();
  double width = 0.0, upper = 0.0, fore = 0.0, hip = 0.0;
  for (std::size_t f = 0; f < frames; ++f) {
    R_WT[f] = s.global(static_cast<std::int64_t>(f), th).toRotationMatrix() * thorax.calibration;
    positions[f] = s.joint_positions(static_cast<std::int64_t>(f));
    const Eigen::Matrix3Xd& P = positions[f];
    auto col = [&](std::size_t j) { return Vector3d(P.col(static_cast<Eigen::Index>(j))); };
    auto in_T = [&](const Vector3d& p) { return Vector3d(R_WT[f].transpose() * (p - col(th))); };
    mid_T += in_T(0.5 * (col(hr) + col(hl)));
    neck_T += in_T(col(neck));
    if (head >= 0) head_T += in_T(col(static_cast<std::size_t>(head)));
    pelvis_T += in_T(hips ? Vector3d(0.5 * (col(pr) + col(pl))) : col(0));
    width += 0.5 * (col(hr) - col(hl)).norm();
    upper += 0.5 * ((col(scored[0]) - col(hr)).norm() + (col(scored[2]) - col(hl)).norm());
    fore += 0.5 * ((col(scored[1]) - col(scored[0])).norm() + (col(scored[3]) - col(scored[2])).norm());
    if (hips) hip += 0.5 * (col(pr) - col(pl)).norm();
  }
  const double inv = 1.0 / static_cast<double>(frames);
  // The thorax point relative to the thorax joint, in T.
  const Vector3d notch_T = mid_T * inv - Vector3d(d.shoulder_depth, d.shoulder_height, 0.0);
  d.shoulder_width = width * inv;
  d.upper_arm = upper * inv;
  d.forearm = fore * inv;
  if (hips) d.hip_width = hip * inv;
  const Vector3d neck_offset = neck_T * inv - notch_T, pelvis_offset = pelvis_T * inv - notch_T;
  d.neck_depth = neck_offset.x();
  d.neck_height = neck_offset.y();
  d.pelvis_depth = pelvis_offset.x();
  d.pelvis_height = pelvis_offset.y();
  // The head's centre: the skull-base joint's mean offset from the neck joint in T, carried on
  // along it by kHeadCentreBeyondJoint (scaled with the upper arm); its lateral part is dropped.
  // A centre that would not lie above the neck keeps the default head.
  const Vector3d skull_base = (head_T - neck_T) * inv;
  if (head >= 0 && skull_base.norm() > 1e-3) {
    const double scale = std::clamp(d.upper_arm / kReferenceUpperArm, 0.5, 2.0);
    const Vector3d centre = skull_base + kHeadCentreBeyondJoint * scale * skull_base.normalized();
    if (centre.y() > 0.0) {
      d.head_depth = centre.x();
      d.head_height = centre.y();
    }
  }
  if (!(d.upper_arm > 1e-3) || !(d.forearm > 1e-3) || !(d.shoulder_width > 1e-3) || !(d.pelvis_height < 0.0)) {
    throw InvalidInputError(s.source + ": coincident arm joints, or the pelvis not below the shoulders");
  }
  const kinematics::Body body = kinematics::upper_body(d);

  const capture::ArmExtraction arm_r = capture::extract_arm(s, capture::Side::kRight, map);
  const capture::ArmExtraction arm_l = capture::extract_arm(s, capture::Side::kLeft, map);
  const int rs = body.index("right_shoulder"), re = body.index("right_elbow");
  const int ls = body.index("left_shoulder"), le = body.index("left_elbow");
  out.poses.reserve(frames);
  out.joints.reserve(frames);
  out.floor.reserve(frames);
  for (std::size_t f = 0; f < frames; ++f) {
    const auto fi = static_cast<Eigen::Index>(f);
    kinematics::BodyPose pose = body.neutral_pose();
    pose.joints[0].rotation = rotation::canonicalize(Quaterniond(R_WT[f]));
    pose.root_translation = positions[f].col(static_cast<Eigen::Index>(th)) + R_WT[f] * notch_T - body.joint(0).offset;
    const capture::ArmExtraction* arms[2] = {&arm_r, &arm_l};
    const int shoulders[2] = {rs, ls}, elbows[2] = {re, le};
    for (int a = 0; a < 2; ++a) {
      const io::PoseTable& t = arms[a]->table;
      pose.joints[static_cast<std::size_t>(shoulders[a])].rotation = t.joints[0].quaternion(fi);
      pose.joints[static_cast<std::size_t>(elbows[a])].angles = t.joints[1].values.col(fi);
    }
    std::array<Vector3d, 4> truth;
    for (std::size_t k = 0; k < 4; ++k) truth[k] = positions[f].col(static_cast<Eigen::Index>(scored[k]));
    const std::array<Vector3d, 4> model = scored_joints(body, pose);
    double worst = 0.0;
    for (std::size_t k = 0; k < 4; ++k) worst = std::max(worst, (model[k] - truth[k]).norm());
    out.floor.push_back(worst);
    out.joints.push_back(truth);
    out.poses.push_back(std::move(pose));
  }
  return out;
}

}  // namespace jointlimits::tracking

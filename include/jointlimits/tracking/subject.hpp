#pragma once
/// @file
/// A motion-capture skeleton as the tracker's subject (docs/tracking.md): the built-in upper
/// body's dimensions measured on the skeleton's motion, and per frame the skeleton's pose in
/// the body's coordinates (the ground truth a tracker starts from and is scored against).
///
/// - **Thorax.** The body's root frame is the anatomical thorax T of capture::thorax_calibration
///   (the frame the shoulder quaternions are expressed in), placed at the body's thorax point:
///   the point `shoulder_depth` in front of and `shoulder_height` above the midpoint of the two
///   shoulder joints at rest (the default dimensions' offsets), carried rigidly by the skeleton's
///   thorax joint.
/// - **Arms.** The shoulder and elbow of each side are capture::extract_arm's (left arms in the
///   mirrored right-arm coordinates, as kinematics::upper_body's mirrored joints store them):
///   the same rotations a limit model learned from this skeleton sees. Wrists and neck stay at
///   their zero pose (not measured).
/// - **Dimensions**, averaged over the frames (rest poses need not be anatomical). Shoulder
///   half-width: half the distance between the shoulder joints; upper arm and forearm: the
///   distances shoulder → elbow → wrist, averaged over the two sides; pelvis from the
///   skeleton's root joint; hip width from the hip joints when the map's legs are in the
///   skeleton; neck from the neck joint; head from the map's head joint when the skeleton has
///   it (below). Everything else keeps its default.
/// - **Head.** The map's head joint is the base of the skull (BVH `Head`, ASF `head`): about 6 cm
///   above the neck joint on Bandai Namco's skeletons, 17 cm on HDM05's. The head's centre is taken
///   kHeadCentreBeyondJoint farther along the neck → head direction (the mean offset in T, its
///   lateral part dropped), scaled by upper_arm / kReferenceUpperArm clamped to [0.5, 2]: an
///   adult's skull centre about 8.5 cm above its base, the proportion the stereo benchmark's
///   capsule head uses too (docs/stereo-benchmark.md; it scales by the first frame's arms, this by
///   the mean, so the two agree closely, not exactly). Without the head joint, with it within 1 mm
///   of the neck, or with a centre not above the neck, the default head is kept. Before 2026-12-24
///   the head kept the default 16 cm above the neck on every skeleton, 9 cm too low on HDM05's
///   (docs/tracking.md).
///
/// The skeleton's shoulder joints move with its clavicles; the body's shoulders are fixed on the
/// thorax. So even at the true pose the body's elbows and wrists sit up to a few centimetres from
/// the skeleton's (5–12 mm on average over the tracking benchmark's Bandai Namco sequences):
/// `SubjectMotion::floor` measures that model error per frame.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/capture/skeleton_arm.hpp"
#include "jointlimits/io/skeleton.hpp"
#include "jointlimits/kinematics/body.hpp"

namespace jointlimits::tracking {

/// The head's centre beyond the skull-base joint, metres, for an upper arm of kReferenceUpperArm.
inline constexpr double kHeadCentreBeyondJoint = 0.085;
/// The upper-arm length the head's proportion is given for, metres.
inline constexpr double kReferenceUpperArm = 0.27;

/// The arm joints scored: right elbow, right wrist, left elbow, left wrist.
inline constexpr std::array<const char*, 4> kScoredJoints{"right_elbow", "right_wrist", "left_elbow", "left_wrist"};

struct SubjectMotion {
  kinematics::UpperBodyDimensions dimensions;
  /// Per skeleton frame, the pose of kinematics::upper_body(dimensions).
  std::vector<kinematics::BodyPose> poses;
  /// Per skeleton frame, the skeleton's own elbow and wrist centres (kScoredJoints order), world.
  std::vector<std::array<Eigen::Vector3d, 4>> joints;
  /// Per skeleton frame, the largest distance between a scored joint of the body at `poses` and
  /// the skeleton's (metres): the error of a perfect tracker with this body model.
  std::vector<double> floor;
};

/// @throws InvalidInputError if a joint of the map is missing, the rest pose is degenerate, or
///         the skeleton has no frame.
[[nodiscard]] SubjectMotion subject_motion(const io::SkeletonMotion& skeleton, const capture::SkeletonMap& map);

/// World positions of the scored joints (kScoredJoints order) of `body` at `pose`.
/// @throws InvalidInputError if the body lacks one of them, or as kinematics::forward_kinematics.
[[nodiscard]] std::array<Eigen::Vector3d, 4> scored_joints(const kinematics::Body& body, const kinematics::BodyPose& pose);

}  // namespace jointlimits::tracking

#pragma once
/// @file
/// Joint angles of a skeleton file (BVH, ASF/AMC) → the shoulder quaternion and elbow angles of
/// docs/conventions.md, relative to the parent segment (the thorax for the humerus, the humerus
/// for the forearm), so that skeleton files and marker files give comparable clouds.
///
/// The file's joint frames are arbitrary, so each segment gets a constant calibration from the
/// rest pose (all channels zero): the anatomical thorax at rest is built from joint positions
/// (y from the thorax joint to the neck joint, z from the left to the right shoulder joint), and
/// the rest pose is taken to have zero humeral axial rotation and zero forearm twist — palms
/// down in a T-pose, palms to the thighs with the arms hanging — which is how BVH and Acclaim
/// rest poses are defined in practice: the anatomical humerus at rest is the pure swing that
/// takes the hanging direction to the rest arm direction, the forearm likewise from the humerus.
/// When the motion flexes the elbow, the hinge fixes the humerus's twist instead (the functional
/// hinge): the normal of the plane the forearm (elbow → wrist) sweeps in the humerus, or, when
/// those directions span no clear plane, the principal axis of the elbow joint's rotation. The
/// plane comes first because an elbow joint may also carry the forearm's twist (Bandai Namco's
/// do), which tilts the rotation's principal axis off the hinge (by up to 41° there) and pushes
/// the forearm out of the flexion plane (up to 25° RMS); the plane is blind to the twist. Either way, elbows flex forward: if the median flexion comes
/// out negative, the hinge's sign is reversed, or, without a hinge, the rest twist is taken as a
/// half turn (some rest poses, e.g. Bandai Namco's left arms, are not zero-twist).
/// Left arms are mirrored (z → −z in the thorax) like marker data.
///
/// A forearm joint with three rotation channels is projected onto "zy"; the rotation left over
/// (mostly the carrying-angle / abduction of the elbow) is reported as the residual.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/capture/arm.hpp"
#include "jointlimits/io/skeleton.hpp"

namespace jointlimits::capture {

/// Joint names playing each role. Positions are joint origins.
struct SkeletonArmJoints {
  std::string humerus;  ///< joint whose frame moves with the upper arm; its origin is the shoulder
  std::string elbow;    ///< joint whose origin is the elbow centre
  std::string forearm;  ///< joint whose frame moves with the distal forearm (carries the twist)
  std::string wrist;    ///< joint whose origin is the wrist centre
};

struct SkeletonMap {
  std::string name;    ///< "cmu-bvh", "bandai-namco-bvh", "acclaim-asf"
  std::string thorax;  ///< joint whose frame moves with the thorax; its origin is the thorax point
  std::string neck;    ///< joint above the thorax (defines up at rest)
  /// Joint whose origin is the base of the skull (the head bone's start). detect() does not
  /// require it (the arm and capture code do not use it); the stereo renderer does.
  std::string head;
  SkeletonArmJoints right, left;

  /// The built-in maps for the skeletons of the shared data (CMU BVH, Bandai Namco BVH, Acclaim
  /// ASF as used by CMU and HDM05); nullopt when no built-in map has all its joints in `skeleton`
  /// (the head excepted).
  [[nodiscard]] static std::optional<SkeletonMap> detect(const io::SkeletonMotion& skeleton);
  /// The index of joint `name` in `skeleton`.
  /// @throws InvalidInputError naming the joint, the file and this map when it is absent.
  [[nodiscard]] std::size_t index(const io::SkeletonMotion& skeleton, const std::string& name) const;
};

/// The rest pose of a skeleton (all channels zero): per joint its global orientation (the
/// joint's axis frame: identity for BVH, the ASF `axis`) and the position of its origin, by
/// forward kinematics of the offsets, in the file's world frame (metres).
struct SkeletonRest {
  std::vector<Eigen::Matrix3d> orientation;
  std::vector<Eigen::Vector3d> position;
};
/// @throws InvalidInputError if the joints are not in parent-first order.
[[nodiscard]] SkeletonRest rest_pose(const io::SkeletonMotion& skeleton);

/// The anatomical thorax frame T (docs/conventions.md: x forward, y up, z right) of a skeleton
/// and its constant calibration: at any frame, R_WT = global(frame, thorax) · calibration, the
/// frame extract_arm expresses the humerus in. At rest, y points from the thorax joint to the
/// neck joint and z from the left to the right shoulder joint (orthogonalised).
struct ThoraxCalibration {
  Eigen::Matrix3d rest = Eigen::Matrix3d::Identity();         ///< R_WT at rest
  Eigen::Matrix3d calibration = Eigen::Matrix3d::Identity();  ///< thorax joint frame → T
};
/// @throws InvalidInputError when a joint of the map is missing or the rest pose is degenerate.
[[nodiscard]] ThoraxCalibration thorax_calibration(const io::SkeletonMotion& skeleton, const SkeletonMap& map,
                                                   const SkeletonRest& rest);

/// @throws InvalidInputError when a joint of the map is not in the skeleton or the rest pose is
///         degenerate (coincident joints).
[[nodiscard]] ArmExtraction extract_arm(const io::SkeletonMotion& skeleton, Side side, const SkeletonMap& map);

}  // namespace jointlimits::capture

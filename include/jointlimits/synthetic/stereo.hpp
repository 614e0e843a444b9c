#pragma once
/// @file
/// Synthetic stereo benchmark from real motion capture (issue 6, item 4; docs/stereo-benchmark.md).
///
/// A ground-truth body surface made of capsules around the bones of a mocap skeleton (a surface
/// of another kind than the tracker's metaballs) is seen by one fixed front stereo camera and
/// turned into the noisy, holey point cloud a 640 × 480 stereo rig at 14 Hz would give: only
/// visible points, depth noise of a disparity error σ_d, mismatched outliers, holes, no
/// background. Everything is in the motion capture's world frame, metres, so the tracker and
/// the ground truth share it.
///
/// Pipeline: find_body_joints → body_points (per frame) → capsule_body → place_camera (once, at
/// the start frame) → stereo_cloud (render_depth + noise); make_stereo_sequence runs it over a
/// resampled stretch of a motion; write_stereo_sequence writes it.
///
/// Camera frame C (OpenCV's): x right in the image, y down, z along the optical axis; pixel
/// (u, v) has its centre at column u, row v (0-based), its ray is ((u − cx)/f, (v − cy)/f, 1), so
/// the ray parameter is the depth Z. The left camera is the reference; the right one sits at
/// +baseline along x_C. Disparity d = f B / Z.
///
/// Randomness: frame k of a sequence uses std::mt19937_64 seeded with
/// seed + 0x9E3779B97F4A7C15 · (k + 1) (mod 2⁶⁴), numbers built by core/random.hpp; the same
/// seed gives the same clouds on every platform.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/io/point_cloud.hpp"
#include "jointlimits/io/skeleton.hpp"

namespace jointlimits::synthetic {

// ---------------------------------------------------------------------------------------------
// Body

/// The points within `radius` of the segment [a, b]; metres, world frame.
struct Capsule {
  std::string name;  ///< body part, e.g. "right_forearm", "trunk_upper_left"
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// Skeleton joints playing each role: indices into SkeletonMotion::joints, joint origins.
struct BodyJoints {
  std::string map;  ///< the capture::SkeletonMap used: "cmu-bvh", "bandai-namco-bvh", "acclaim-asf"
  int pelvis = -1;  ///< the pelvis joint (cmu/bandai "Hips", acclaim "root")
  int thorax = -1;  ///< SkeletonMap::thorax
  int neck = -1;    ///< SkeletonMap::neck
  int head = -1;    ///< SkeletonMap::head: the base of the skull (required here)
  struct Limbs {
    int shoulder = -1, elbow = -1, wrist = -1;  ///< SkeletonMap humerus, elbow, wrist
    /// First joint below the wrist (breadth first) whose offset is at least 1 cm: gives the
    /// hand's direction; −1 if none (Bandai Namco).
    int hand = -1;
    int hip = -1, knee = -1, ankle = -1;        ///< capture::leg_joints
  };
  Limbs right, left;
};

/// The roles of `motion`'s joints, from capture::SkeletonMap::detect and capture::leg_joints.
/// @throws InvalidInputError when no built-in map fits the skeleton or a role's joint is missing.
[[nodiscard]] BodyJoints find_body_joints(const io::SkeletonMotion& motion);

/// Landmarks of the body at one frame, world frame, metres: joint origins, except `hand_end`.
struct BodyPoints {
  Eigen::Vector3d pelvis = Eigen::Vector3d::Zero(), thorax = Eigen::Vector3d::Zero();
  Eigen::Vector3d neck = Eigen::Vector3d::Zero(), head = Eigen::Vector3d::Zero();
  struct Side {
    Eigen::Vector3d shoulder = Eigen::Vector3d::Zero(), elbow = Eigen::Vector3d::Zero(), wrist = Eigen::Vector3d::Zero();
    /// End of the hand's axis: wrist + 0.4 · |wrist − elbow| along the direction to the hand
    /// joint (along the forearm when the skeleton has none).
    Eigen::Vector3d hand_end = Eigen::Vector3d::Zero();
    Eigen::Vector3d hip = Eigen::Vector3d::Zero(), knee = Eigen::Vector3d::Zero(), ankle = Eigen::Vector3d::Zero();
  };
  Side right, left;
};

/// @throws InvalidInputError if `frame` is outside the motion.
[[nodiscard]] BodyPoints body_points(const io::SkeletonMotion& motion, const BodyJoints& joints, std::int64_t frame);

/// Capsule radii of an adult whose upper arm (shoulder to elbow joint centre) is
/// `reference_upper_arm` long; a skeleton is scaled by its own upper-arm length (body_scale).
/// Defaults: circumferences of an average adult (upper arm 30 cm, forearm 24 cm, thigh 47 cm,
/// calf 31 cm, neck 31 cm), chest depth 20 cm, hip breadth ≈ hip-joint distance + 18 cm, head
/// 18 cm broad; mocap skeletons put the elbow 0.24–0.28 m below the shoulder.
struct CapsuleBodyOptions {
  double reference_upper_arm = 0.27;  ///< m
  double pelvis = 0.09;     ///< capsule between the hip joints
  double trunk = 0.10;      ///< four capsules, two columns from the hips to below the neck
  /// Distance of each trunk column from the midline, as a fraction of the shoulder distance
  /// (0.18 → trunk about 0.33 m wide at reference size).
  double trunk_half_width = 0.18;
  double shoulders = 0.055; ///< capsule between the shoulder joints (the girdle)
  double neck = 0.05;
  double head = 0.09;       ///< axis from 0.05 to 0.12 m (at reference size) above the head joint
  double upper_arm = 0.048;
  double forearm = 0.038;
  double hand = 0.03;
  double thigh = 0.075;
  double shank = 0.05;
  /// Whole legs (thighs and shanks). false (the default): the benchmark's camera frames the upper
  /// body, so only the top `thigh_top` of each thigh is in view below the hips, and no shank
  /// (the tracker's body has no legs; docs/stereo-benchmark.md).
  bool legs = false;
  double thigh_top = 0.3;  ///< fraction of the hip → knee segment rendered without `legs`
};

/// Mean upper-arm length of both sides / reference_upper_arm, clamped to [0.5, 2].
[[nodiscard]] double body_scale(const BodyPoints& p, const CapsuleBodyOptions& options = {});

/// The capsules of the body (pelvis, 4 trunk, shoulders, neck, head, per side upper arm,
/// forearm, hand, thigh (its top only without `legs`) and, with `legs`, shank: 18 or 16),
/// radii × `scale`.
/// @throws InvalidInputError for a non-positive or non-finite radius or scale.
[[nodiscard]] std::vector<Capsule> capsule_body(const BodyPoints& p, double scale, const CapsuleBodyOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Camera

/// A rectified stereo pair; the pose is the left (reference) camera's.
struct StereoCamera {
  int width = 640, height = 480;  ///< pixels
  double focal = 525.0;           ///< pixels (Kinect / Bumblebee class)
  double cx = 319.5, cy = 239.5;  ///< principal point, pixels
  double baseline = 0.12;         ///< metres
  Eigen::Matrix3d R_WC = Eigen::Matrix3d::Identity();  ///< columns: x_C, y_C, z_C in the world
  Eigen::Vector3d p_WC = Eigen::Vector3d::Zero();      ///< optical centre in the world

  /// Ray of pixel (u, v) in C, scaled so that its z is 1 (ray parameter = depth).
  [[nodiscard]] Eigen::Vector3d ray(double u, double v) const { return {(u - cx) / focal, (v - cy) / focal, 1.0}; }
  /// Disparity (pixels) of depth Z (metres): f B / Z.
  [[nodiscard]] double disparity(double Z) const { return focal * baseline / Z; }
  /// Standard deviation of depth at Z for a disparity error σ_d (pixels): Z² σ_d / (f B).
  [[nodiscard]] double depth_sigma(double Z, double sigma_d) const { return Z * Z * sigma_d / (focal * baseline); }
};

struct CameraOptions {
  int width = 640, height = 480;
  double focal = 525.0;    ///< pixels; principal point at the image centre
  double baseline = 0.12;  ///< metres
  double distance = 2.5;   ///< metres from the thorax joint, horizontally
  double azimuth = 0.0;    ///< radians about the vertical; positive moves the camera to the subject's left
  double height_offset = 0.0;  ///< metres above the thorax joint
};

/// The camera `distance` in front of the subject at `p` (the start frame), at the thorax joint's
/// height, level and looking at it. World up: the world axis (±x, ±y, ±z) closest to pelvis →
/// neck. Forward: up × (right shoulder − left shoulder), made horizontal (docs/conventions.md:
/// anterior = superior × right).
/// @throws InvalidInputError for bad options or shoulders that do not define a horizontal direction.
[[nodiscard]] StereoCamera place_camera(const BodyPoints& p, const CameraOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Rendering and noise

/// Nearest capsule surface per pixel, by ray casting every pixel centre.
struct DepthImage {
  int width = 0, height = 0;
  std::vector<double> depth;  ///< Z in metres, row-major (v · width + u); 0 where no capsule
  std::vector<int> capsule;   ///< index of the capsule hit, −1 where none
};

/// Only capsules entirely in front of the camera by more than 1 cm are tested per pixel of their
/// screen box; a capsule reaching closer is tested at every pixel.
/// @throws InvalidInputError for a non-finite capsule or a non-positive radius, or a bad camera.
[[nodiscard]] DepthImage render_depth(const StereoCamera& camera, const std::vector<Capsule>& capsules);

/// Stereo defects. Pixels are full-resolution pixels.
struct StereoNoise {
  double sigma_disparity = 0.2;   ///< σ_d, pixels: σ_Z = Z² σ_d / (f B)
  double outlier_fraction = 0.03; ///< of the returned points, mismatched
  double outlier_min = 2.0;       ///< pixels: an outlier's disparity error is ±U[min, max]
  double outlier_max = 12.0;
  int hole_count = 4;             ///< round blobs of missing pixels, centred on the body
  double hole_radius_min = 6.0;   ///< pixels
  double hole_radius_max = 18.0;
  int dropout_cell = 16;          ///< textureless dropouts: square cells of this size (pixels) ...
  double dropout_fraction = 0.05; ///< ... each lost with this probability
  double max_incidence = 1.3962634015954636;  ///< radians (80°): steeper surface pixels do not match
  int point_budget = 3000;        ///< points returned (fewer when fewer pixels survive)
};

/// One stereo cloud; per point i: its pixel, the true depth there, the capsule hit, whether it
/// is an outlier.
struct StereoCloud {
  Eigen::Matrix3Xd points;               ///< 3 × n, world frame, metres
  std::vector<Eigen::Vector2i> pixels;   ///< (u, v)
  std::vector<double> true_depth;        ///< Z of the capsule surface at the pixel
  std::vector<int> capsule;              ///< index into the capsules rendered
  std::vector<std::uint8_t> outlier;     ///< 1 for a mismatched point
  int visible_pixels = 0;                ///< pixels that see the body
  int matched_pixels = 0;                ///< of those, left after holes, dropouts and grazing angles
};

/// Renders `capsules`, drops holes, dropout cells and grazing pixels, picks min(point_budget,
/// matched) pixels uniformly at random (returned in raster order), then, per point, perturbs the
/// disparity: exactly round(outlier_fraction · n) random points by ±U[outlier_min, outlier_max]
/// pixels (the sign flipped if the disparity would fall below 1 px), the others by σ_d · N(0, 1)
/// (Box–Muller; clamped to ≥ 0.5 px), and puts the point at depth f B / d' on the pixel's ray.
/// @throws InvalidInputError for bad options (negative or non-finite values, inverted ranges,
///         fractions outside [0, 1]) and as render_depth.
[[nodiscard]] StereoCloud stereo_cloud(const StereoCamera& camera, const std::vector<Capsule>& capsules,
                                       const StereoNoise& noise, std::uint64_t seed);

// ---------------------------------------------------------------------------------------------
// Sequences

struct StereoSequenceOptions {
  double rate = 14.0;         ///< frames per second of the benchmark
  double source_rate = 0.0;   ///< frames per second of the motion when it has none (AMC: 120 for HDM05)
  std::uint64_t seed = 1;
  CameraOptions camera;
  CapsuleBodyOptions body;
  StereoNoise noise;
};

struct StereoFrame {
  std::int64_t frame = 0;         ///< 0, 1, 2, ...
  double time = 0.0;              ///< frame / rate, seconds
  std::int64_t source_index = 0;  ///< index into the motion's frames (nearest frame)
  std::int64_t source_frame = 0;  ///< the motion's frame number: first_frame + source_index
  BodyPoints truth;
  std::vector<Capsule> capsules;
  StereoCloud cloud;
};

struct StereoSequence {
  std::string source;        ///< the motion's source (path)
  BodyJoints joints;
  StereoCamera camera;
  double scale = 1.0;        ///< body_scale at the start frame
  std::int64_t start_index = 0;
  StereoSequenceOptions options;
  std::vector<StereoFrame> frames;
};

/// `frame_count` benchmark frames from motion frame index `start_index`: frame k shows the
/// motion's frame nearest to time k / rate after the start, start_index + round(k · source_rate /
/// rate) (nearest frame, no interpolation); the camera is placed at the start frame and stays.
/// @throws InvalidInputError when the skeleton has no built-in map, the motion has no rate and
///         options.source_rate is 0, start_index < 0, frame_count < 1, or the motion ends before
///         the last frame (the message says how many frames fit), and as stereo_cloud.
[[nodiscard]] StereoSequence make_stereo_sequence(const io::SkeletonMotion& motion, std::int64_t start_index,
                                                  std::int64_t frame_count, const StereoSequenceOptions& options = {});

/// Ground-truth joints in CSV column order: pelvis, thorax, neck, head, then right and left
/// shoulder, elbow, wrist, hip, knee, ankle (e.g. "right_elbow").
[[nodiscard]] std::vector<std::pair<std::string, Eigen::Vector3d>> ground_truth_joints(const BodyPoints& p);

/// The ground-truth CSV: header "frame,time,source_frame,<joint>.x,<joint>.y,<joint>.z,...",
/// one row per frame, shortest round-trip numbers, metres in the world frame.
[[nodiscard]] std::string ground_truth_csv(const StereoSequence& sequence);

/// The clouds as io::CloudFrame (frame, time, points).
[[nodiscard]] std::vector<io::CloudFrame> cloud_frames(const StereoSequence& sequence);

enum class CloudFiles {
  kPlyPerFrame,   ///< frame_0000.ply, frame_0001.ply, ... (binary little-endian float)
  kSequenceFile,  ///< clouds.jlpc (io::write_cloud_sequence)
};

/// Writes into `folder` (created if missing): the clouds, ground_truth.csv and sequence.json
/// (source, map, options, seed, camera, joint names: everything needed to regenerate it).
/// Every file is written atomically.
/// @throws IoError if the folder cannot be created or a file written.
void write_stereo_sequence(const StereoSequence& sequence, const std::string& folder, CloudFiles clouds);

}  // namespace jointlimits::synthetic

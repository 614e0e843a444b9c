#pragma once
/// @file
/// Tracking a sequence of point clouds and scoring it (docs/tracking.md): the subject file a
/// benchmark sequence carries, the frame-by-frame run with warm starts, and the metrics of
/// issue 6 (elbow and wrist position errors, invalid frames, failures, time per frame).

#include <array>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/io/point_cloud.hpp"
#include "jointlimits/io/skeleton.hpp"
#include "jointlimits/kinematics/body.hpp"
#include "jointlimits/tracking/shape_fit.hpp"
#include "jointlimits/tracking/subject.hpp"
#include "jointlimits/tracking/tracker.hpp"

namespace jointlimits::tracking {

/// What a tracker needs to run on a benchmark sequence and be scored: the subject's body and,
/// per benchmark frame, the true pose and the true scored joints (subject.json).
struct SequenceTruth {
  std::string source;  ///< the motion file the sequence was made from
  kinematics::UpperBodyDimensions dimensions;
  std::vector<std::int64_t> frames;  ///< benchmark frame numbers (the clouds')
  std::vector<kinematics::BodyPose> poses;
  std::vector<std::array<Eigen::Vector3d, 4>> joints;  ///< kScoredJoints order, world, metres
  std::vector<double> floor;  ///< SubjectMotion::floor at each frame
};

/// The truth at motion frame indices `indices` (one per benchmark frame, numbered `frames`).
/// @throws InvalidInputError on an index outside the motion or a size mismatch.
[[nodiscard]] SequenceTruth sequence_truth(const SubjectMotion& subject, const std::vector<std::int64_t>& indices,
                                           const std::vector<std::int64_t>& frames, std::string source);

/// subject.json (docs/tracking.md): quaternions as (w, x, y, z), metres.
[[nodiscard]] std::string truth_to_json(const SequenceTruth& truth);
/// @throws DataError naming the source and the JSON pointer on malformed content (every size
///         checked before anything is allocated, every pose checked against the body).
[[nodiscard]] SequenceTruth truth_from_json(const std::string& text, const std::string& source);
/// @throws IoError if unreadable, DataError as truth_from_json.
[[nodiscard]] SequenceTruth read_truth(const std::string& path);

/// The stereo rig's depth noise (TrackerParams::depth_noise) from a benchmark's sequence.json
/// (synthetic::write_stereo_sequence; docs/stereo-benchmark.md): camera.p_WC, the optical axis
/// (the third column of camera.R_WC_rows), camera.focal_px, camera.baseline_m and
/// noise.sigma_disparity_px; σ_s is `surface_sigma`.
/// @throws DataError naming `source` and the JSON pointer of a missing or bad value.
[[nodiscard]] DepthNoise depth_noise_from_json(const std::string& text, const std::string& source, double surface_sigma);

/// One tracked frame.
struct TrackedFrame {
  std::int64_t frame = 0;
  double time = 0.0;
  FrameFit fit;
  /// Wall time of the frame's starts (their predictions and the limb search) and fits
  /// (Tracker::fit, once per start).
  double milliseconds = 0.0;
  /// The start whose fit was kept (track_sequence's `starts`): 0 the prediction, 1 the previous
  /// result, 2 the plain constant-velocity prediction, 3 the limb search's (LimbSearch).
  int start = 0;
  int points = 0;
  /// With truth: per scored joint, the distance to the true joint (metres), and the largest.
  std::optional<std::array<double, 4>> errors;
  double max_error = 0.0;
  bool failure = false;  ///< some scored joint more than `failure_distance` from the truth
};

struct TrackSummary {
  int frames = 0;
  int invalid_frames = 0;   ///< frames whose result violates the limit model
  int failures = 0;
  double elbow_error_mm = 0.0;  ///< mean over frames and both elbows (with truth)
  double wrist_error_mm = 0.0;
  double floor_mm = 0.0;        ///< mean model error at the true poses (with truth)
  /// What joint positions cannot see (with truth): the mean rotation angle between the tracked
  /// and the true pose of the 3-DOF limited joints (the shoulders), and the mean |a2 − true a2|
  /// (wrapped to ±180°) of the 2-DOF ones (the elbows' forearm twist, which moves neither elbow
  /// nor wrist), degrees; over-twisted: joint-frames of 2-DOF joints with that above 90°.
  double shoulder_error_deg = 0.0;
  double twist_error_deg = 0.0;
  int over_twisted = 0;
  double mean_ms = 0.0;         ///< time per frame
  double max_ms = 0.0;
  double mean_iterations = 0.0;
  int projected_frames = 0;
  int start_projected_frames = 0;  ///< frames whose kept fit's start pose was projected first
  int restarted_frames = 0;        ///< frames whose kept fit came from another start than the prediction
  int searched_frames = 0;         ///< frames whose limb search moved a limb, so that its start was fitted too
};

struct TrackRun {
  std::vector<TrackedFrame> frames;
  TrackSummary summary;
  const SequenceTruth* truth = nullptr;  ///< the truth scored against (not owned), or null
};

inline constexpr double kFailureDistance = 0.10;  ///< metres (issue 6: a joint more than 10 cm off)

/// How a frame's start pose is predicted from the previous results (frame 1 always starts at
/// frame 0's result: there is no velocity yet).
enum class Prediction {
  kPrevious,          ///< frame k starts at frame k − 1's result
  kConstantVelocity,  ///< at retract(θ_{k−1}, difference(θ_{k−2}, θ_{k−1})): the last step repeated
  /// The constant-velocity prediction, except that each limited chain (an arm: its limited
  /// joints, the shoulder and elbow, not an unlimited wrist) that is valid at θ_{k−1} and
  /// invalid at the constant-velocity prediction gets its joints' share of the velocity scaled
  /// down, by 8 bisections on the scale, to a valid fraction within 1/256 of where the chain
  /// leaves its valid set. The predicted motion as far as the limits allow, instead of a start
  /// past them that must be projected (docs/tracking.md). The other joints, the root among them,
  /// keep their full velocity; a chain already invalid at θ_{k−1} keeps its own. Without
  /// enforcement (TrackerParams::enforce_limits false), the same as kConstantVelocity.
  kWithinLimits,
  /// Every frame, frame 0 too, starts at its true pose (track_sequence needs the truth): a
  /// diagnostic of the data term, what a fit makes of each cloud from the right answer, without
  /// the losses of tracking. predict() refuses it.
  kTruth,
};

/// The start pose of a frame from the two results before it (`before` = θ_{k−2}, `last` =
/// θ_{k−1}) under `prediction` (track_sequence's rule for frames k ≥ 2).
/// @throws InvalidInputError if a pose does not fit the tracker's body, or prediction is kTruth.
[[nodiscard]] kinematics::BodyPose predict(const Tracker& tracker, const kinematics::BodyPose& before, const kinematics::BodyPose& last,
                                           Prediction prediction);

/// The tracker's body for a sequence, as `jointlimits track` builds it (docs/tracking.md): the
/// upper body of the truth's dimensions, each point explained by its nearest segment
/// (Attachment::kNearestSegment), with its trunk fitted (fit_trunk) to the first cloud at the
/// truth's first pose when `fit` is set and that cloud is the truth's first frame.
struct SequenceBody {
  SoftBody body;
  std::optional<TrunkFit> trunk;     ///< the trunk's fit, when it was done
  bool first_frame_matches = false;  ///< the first cloud's frame number is the truth's first
};
/// @throws InvalidInputError if `truth` or `clouds` has no frame, or as fit_trunk.
[[nodiscard]] SequenceBody sequence_body(const SequenceTruth& truth, const std::vector<io::CloudFrame>& clouds, bool fit);

/// How well a fit explains its cloud of `points` columns, comparable between fits of the same
/// cloud from different starts: Σ w_i r_i² (FrameFit::cost) plus s² for each point with weight 0
/// (points − FrameFit::inliers, the non-finite ones among them, which every fit of the cloud
/// drops alike), s the robust scale (TrackerParams::robust; about what a point at the cut-off
/// adds). Lower is better: a fit that lost a limb's points pays for each of them. A NaN cost
/// scores +∞.
[[nodiscard]] double fit_score(const Tracker& tracker, const FrameFit& fit, std::size_t points);

/// A search over the limbs' joint rotations that gives track_sequence one more start
/// (docs/tracking.md, "Limb search"): a limb that moved farther between two frames than the fit
/// reaches (a wrist 15–28 cm at 14 Hz on the benchmark's fast clips) is put back near its points
/// before the fit, which then competes with the fit from the prediction by fit_score.
struct LimbSearch {
  /// The rotation step, radians: each joint's candidates are moved by `step` and 2·`step` along
  /// each of the 3^d − 1 directions of {−1, 0, 1}^d (normalised) of its d-DOF tangent space.
  double step = 25.0 * std::numbers::pi / 180.0;
  int keep = 4;         ///< candidates kept after each joint of the chain (the best by score)
  int points = 600;     ///< at most this many cloud points within the limb's reach are scored
  /// A limb is moved only if its best candidate scores this many saturated points better than
  /// the start (the score's unit, L² per point: SoftBody's level squared).
  double threshold = 5.0;
};

/// For each limited chain (Tracker::limited_joints: an arm's shoulder and elbow), parents first:
/// candidates are generated joint by joint from the `keep` best of the joint before (the start
/// itself always among the first joint's), each scored as Σ min(D_i², L²) over at most `points`
/// cloud points within the chain's reach of its first joint (every k-th of them; D the soft
/// body's algebraic distance at the candidate, L its level; the reach is the distance from the
/// first joint to its farthest descendant at the start, plus 15 cm). With
/// TrackerParams::enforce_limits, a candidate whose chain is invalid under the model is not
/// scored. The chain takes its best candidate if that scores more than `threshold`·L² below the
/// start (`threshold` points of the scored subsample), and keeps the start otherwise; every
/// joint outside the chains keeps its state bit for bit. A tracker without a model has no chain:
/// the start comes back. Deterministic.
/// @throws InvalidInputError on a bad parameter (step not in (0, π/2], keep or points < 1,
///         threshold < 0 or not finite) or as kinematics::check_pose.
[[nodiscard]] kinematics::BodyPose search_limbs(const Tracker& tracker, const kinematics::BodyPose& start,
                                                const Eigen::Ref<const Eigen::Matrix3Xd>& cloud, const LimbSearch& search = {});

/// Tracks `clouds` in order: frame k starts from the prediction, frame 0 from `start`.
/// With `truth` (same frame count), scores every frame.
///
/// `starts` (1–3): from frame 2 on, each frame is fitted from up to this many starts and the fit
/// with the lowest fit_score is kept (the earlier start on ties): the prediction; then the
/// previous result (a limb that stopped or turned back); then the plain constant-velocity
/// prediction (a limited arm that the within-limits prediction shortened). A start equal to an
/// earlier one is skipped: the previous result under Prediction::kPrevious, the constant-velocity
/// one under kConstantVelocity, and under kWithinLimits whenever no arm was shortened (always
/// without enforcement). Each start fitted costs a fit; they run in parallel on the hardware
/// threads, and the result does not depend on them (docs/tracking.md, "Several starts").
/// With `limb_search`, from frame 1 on (except under kTruth) one more start competes, last:
/// search_limbs from the prediction (skipped when it moved no limb). Its time counts in the
/// frame's milliseconds.
/// @throws InvalidInputError if truth is given with another frame count, starts is not 1–3,
///         prediction is kTruth without the truth, a limb_search parameter is out of range
///         (before any frame), or as Tracker::fit.
[[nodiscard]] TrackRun track_sequence(const Tracker& tracker, const kinematics::BodyPose& start,
                                      const std::vector<io::CloudFrame>& clouds, const SequenceTruth* truth = nullptr,
                                      Prediction prediction = Prediction::kWithinLimits, int starts = 1,
                                      const std::optional<LimbSearch>& limb_search = std::nullopt);

/// The per-frame CSV (docs/tracking.md): frame, time, points, iterations, milliseconds, cost,
/// inliers, valid, projected, start_projected, one margin column per limited joint, the angles of the 1- and
/// 2-DOF limited joints in degrees (with truth each followed by the true one), and with truth
/// the four joint errors in millimetres, the largest and failure; last, start (TrackedFrame::start).
/// With truth, `run.truth` must still be alive.
[[nodiscard]] std::string track_csv(const Tracker& tracker, const TrackRun& run);

/// The tracked motion as a skeleton (for io::write_bvh): the body's joints in order, their
/// offsets, per frame every joint's local rotation rest · M(state) (mirroring applied: the
/// actual rotation) and the root translation; fixed leaves (hands, head, pelvis) are end sites.
/// @throws InvalidInputError if rate ≤ 0 or a pose does not fit the body.
[[nodiscard]] io::SkeletonMotion skeleton_motion(const kinematics::Body& body, const std::vector<kinematics::BodyPose>& poses,
                                                 double rate, std::string source);

}  // namespace jointlimits::tracking

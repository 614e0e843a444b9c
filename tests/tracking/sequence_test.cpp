#include "jointlimits/tracking/sequence.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <random>

#include "jointlimits/capture/skeleton_arm.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/io/bvh.hpp"
#include "jointlimits/io/bvh_write.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/testing/data.hpp"
#include "jointlimits/testing/models.hpp"
#include "support/bandai_bvh.hpp"

namespace jl = jointlimits;
namespace jk = jointlimits::kinematics;
namespace jt = jointlimits::tracking;

namespace {

// The body joint `name` of pose `p`.
jk::JointState& joint_of(const jk::Body& body, jk::BodyPose& p, const std::string& name) {
  return p.joints[static_cast<std::size_t>(body.index(name))];
}

// Joint `name` of `p` (a ball joint) turned further by `angle` about its own x axis.
void turn_about_x(const jk::Body& body, jk::BodyPose& p, const std::string& name, double angle) {
  jk::JointState& j = joint_of(body, p, name);
  j.rotation = j.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()));
}

// The neutral pose 1.3 m up and 2 m in front of the camera, both elbows bent (1.2, 0.2) rad and
// both shoulders turned 0.6 rad about z: valid under the synthetic arm model.
jk::BodyPose arms_forward(const jk::Body& body) {
  jk::BodyPose pose = body.neutral_pose();
  pose.root_translation = Eigen::Vector3d(0.0, 1.3, 2.0);
  for (const std::string side : {"right", "left"}) {
    joint_of(body, pose, side + "_elbow").angles = Eigen::Vector2d(1.2, 0.2);
    joint_of(body, pose, side + "_shoulder").rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()));
  }
  return pose;
}

// Appends frame f: 1,500 skin points of the tracker's body at `seen` (seed `seed`), scored
// against the joints at `seen`, with `truth_pose` as the true pose (floor 0).
void add_frame(const jt::Tracker& tracker, int f, const jk::BodyPose& seen, const jk::BodyPose& truth_pose, std::uint64_t seed,
               std::vector<jl::io::CloudFrame>& clouds, jt::SequenceTruth& truth) {
  clouds.push_back({f, f / 14.0, jt::skin_points(tracker.soft_body(), seen, 1500, seed)});
  truth.frames.push_back(f);
  truth.poses.push_back(truth_pose);
  truth.joints.push_back(jt::scored_joints(tracker.body(), seen));
  truth.floor.push_back(0.0);
}

// A random pose of the upper body (every joint moved, the root anywhere).
jk::BodyPose random_pose(const jk::Body& body, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Eigen::VectorXd delta(body.dof());
  for (int k = 0; k < body.dof(); ++k) delta[k] = jl::random::uniform(rng, -0.8, 0.8);
  return jk::retract(body, body.neutral_pose(), delta);
}

jt::SequenceTruth small_truth() {
  jt::SequenceTruth t;
  t.source = "test";
  t.dimensions.upper_arm = 0.29;
  const jk::Body body = jk::upper_body(t.dimensions);
  for (int f = 0; f < 3; ++f) {
    t.frames.push_back(10 + f);
    t.poses.push_back(random_pose(body, 100 + static_cast<std::uint64_t>(f)));
    t.joints.push_back(jt::scored_joints(body, t.poses.back()));
    t.floor.push_back(0.001 * f);
  }
  return t;
}

// sequence_body: the trunk is fitted only to a cloud of the truth's first frame, and only when
// asked; the rest of the body is the default either way.
TEST(TrackingSequenceBody, FitsTheTrunkToTheTruthsFirstFrameOnly) {
  const jt::SequenceTruth t = small_truth();
  jt::SoftBodyParams nearest;
  nearest.attachment = jt::Attachment::kNearestSegment;
  const jt::SoftBody plain = jt::upper_body_soft_body(t.dimensions, {}, nearest);
  std::vector<jl::io::CloudFrame> clouds{{t.frames[0], 0.0, jt::skin_points(plain, t.poses[0], 2000, 3)}};
  const jt::SequenceBody fitted = jt::sequence_body(t, clouds, true);
  EXPECT_TRUE(fitted.first_frame_matches);
  ASSERT_TRUE(fitted.trunk.has_value());
  EXPECT_GT(fitted.trunk->points, 0);
  EXPECT_EQ(fitted.body.metaballs().size(), plain.metaballs().size());
  const jt::SequenceBody unfitted = jt::sequence_body(t, clouds, false);
  EXPECT_FALSE(unfitted.trunk.has_value());
  clouds[0].frame = t.frames[0] + 1;  // not the truth's first frame
  const jt::SequenceBody other = jt::sequence_body(t, clouds, true);
  EXPECT_FALSE(other.first_frame_matches);
  EXPECT_FALSE(other.trunk.has_value());
  for (const jt::SequenceBody* b : {&unfitted, &other}) {
    for (std::size_t i = 0; i < plain.metaballs().size(); ++i) {
      EXPECT_EQ(b->body.metaballs()[i].centre, plain.metaballs()[i].centre);
      EXPECT_EQ(b->body.metaballs()[i].semi_axes, plain.metaballs()[i].semi_axes);
    }
  }
  EXPECT_THROW((void)jt::sequence_body(t, {}, true), jl::InvalidInputError);
}

TEST(TrackingSubjectFile, RoundTripsEveryPoseAndJoint) {
  const jt::SequenceTruth t = small_truth();
  const jt::SequenceTruth r = jt::truth_from_json(jt::truth_to_json(t), "mem");
  ASSERT_EQ(r.frames, t.frames);
  EXPECT_EQ(r.dimensions.upper_arm, 0.29);
  const jk::Body body = jk::upper_body(r.dimensions);
  for (std::size_t f = 0; f < t.frames.size(); ++f) {
    const auto a = jt::scored_joints(body, t.poses[f]), b = jt::scored_joints(body, r.poses[f]);
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_LT((a[k] - b[k]).norm(), 1e-12);
      EXPECT_LT((r.joints[f][k] - t.joints[f][k]).norm(), 1e-12);
    }
    EXPECT_EQ(r.floor[f], t.floor[f]);
  }
}

TEST(TrackingSubjectFile, MalformedFilesNameTheirPlace) {
  const std::string good = jt::truth_to_json(small_truth());
  auto expect_error = [](const std::string& text, const std::string& where) {
    try {
      (void)jt::truth_from_json(text, "s.json");
      ADD_FAILURE() << "accepted: " << where;
    } catch (const jl::DataError& e) {
      EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  };
  expect_error("{", "s.json: byte");
  expect_error("77e777777", "s.json: not valid JSON");  // a number out of range (found by the fuzzer)
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    return s;
  };
  expect_error(replaced("\"upper_body\"", "\"robot\""), "/body");
  expect_error(replaced("\"upper_arm\":", "\"upper_armx\":"), "/dimensions/upper_arm");
  expect_error(replaced("\"upper_arm\": 0.29", "\"upper_arm\": -0.29"), "/dimensions");
  expect_error(replaced("\"right_elbow\": [", "\"right_elbow\": [1,"), "/frames/0/");
  expect_error(replaced("\"version\": 1", "\"version\": 2"), "/version");
}

// The tracked motion written as BVH reads back with the same joint positions as the body's
// forward kinematics (mirrored left arm included).
TEST(TrackingSkeletonMotion, BvhRoundTripKeepsTheBodysJointPositions) {
  const jk::Body body = jk::upper_body();
  std::vector<jk::BodyPose> poses;
  for (std::uint64_t s = 0; s < 5; ++s) poses.push_back(random_pose(body, 7 + s));
  const jl::io::SkeletonMotion m = jt::skeleton_motion(body, poses, 14.0, "test");
  const jl::io::SkeletonMotion back = jl::io::parse_bvh(jl::io::format_bvh(m), "mem.bvh");
  ASSERT_EQ(back.frames(), 5);
  EXPECT_NEAR(back.rate, 14.0, 1e-9);
  jk::BodyData kin;
  for (std::size_t f = 0; f < poses.size(); ++f) {
    jk::forward_kinematics(body, poses[f], kin);
    const Eigen::Matrix3Xd p = back.joint_positions(static_cast<std::int64_t>(f));
    for (int j = 0; j < body.size(); ++j) {
      const std::string& name = body.joint(j).name;
      int k = back.find(name);
      if (k < 0) k = back.find(body.joint(body.parent(j)).name + "_End");  // end sites
      ASSERT_GE(k, 0) << name;
      EXPECT_LT((p.col(k) - kin.frames[static_cast<std::size_t>(j)].origin).norm(), 1e-6) << name << " frame " << f;
    }
  }
  EXPECT_THROW((void)jt::skeleton_motion(body, poses, 0.0, "x"), jl::InvalidInputError);
}

// The head's centre is measured from the map's head joint: its offset from the neck carried
// kHeadCentreBeyondJoint farther (scaled with the upper arm); a skeleton without that joint
// keeps the default head.
TEST(TrackingSubject, HeadIsMeasuredFromTheSkullBaseJointOrKeptWithoutIt) {
  const std::string hierarchy = jointlimits::test_support::bandai_hierarchy("Zrotation Xrotation Yrotation", false);
  std::string motion = "MOTION\nFrames: 3\nFrame Time: 0.0333333333333\n";
  for (int f = 0; f < 3; ++f) {
    motion += "0 95 0 0 0 0";
    // Spine, Chest, Neck, Head; per side (left, then right) Shoulder, UpperArm lowered 60° from
    // the T-pose about z, LowerArm bent 30°–70° about y, Hand.
    for (int j = 0; j < 4; ++j) motion += " 0 0 0";
    const std::string flex = std::to_string(30 + 20 * f);
    motion += " 0 0 0 -60 0 0 0 0 -" + flex + " 0 0 0";
    motion += " 0 0 0 60 0 0 0 0 " + flex + " 0 0 0";
    motion += "\n";
  }
  const jl::io::SkeletonMotion with_head = jl::io::parse_bvh(hierarchy + motion, "head.bvh");
  const auto map = jl::capture::SkeletonMap::detect(with_head);
  ASSERT_TRUE(map.has_value());
  const jk::UpperBodyDimensions d = jt::subject_motion(with_head, *map).dimensions;
  // Head: 10 cm up and 1 cm forward of Neck, no lateral part; upper arm 28 cm.
  EXPECT_NEAR(std::hypot(d.head_depth, d.head_height), std::hypot(0.10, 0.01) + jt::kHeadCentreBeyondJoint * 0.28 / jt::kReferenceUpperArm, 1e-9);
  EXPECT_GT(d.head_depth, 0.0);
  // The same skeleton with its head joint renamed: the map still fits, the head is the default.
  std::string renamed = hierarchy;
  renamed.replace(renamed.find("JOINT Head"), 10, "JOINT Skull");
  const jl::io::SkeletonMotion without = jl::io::parse_bvh(renamed + motion, "skull.bvh");
  ASSERT_TRUE(jl::capture::SkeletonMap::detect(without).has_value());
  const jk::UpperBodyDimensions defaults;
  const jk::UpperBodyDimensions e = jt::subject_motion(without, *map).dimensions;
  EXPECT_EQ(e.head_height, defaults.head_height);
  EXPECT_EQ(e.head_depth, defaults.head_depth);
  EXPECT_EQ(e.upper_arm, d.upper_arm);
}

// On slash_002, whose elbow joints also carry forearm twist, the body at the subject's poses
// missed the wrists by 9 cm (median) while the hinge came from the elbow rotation's principal
// axis (capture/skeleton_arm.hpp); now by under 2 cm.
TEST(TrackingSubject, BodyFollowsARealSkeletonWhoseElbowsAlsoTwist) {
  const auto path = jl::testing::data_file("bvh/bandai-namco/dataset-1_slash_normal_002.bvh");
  if (!path) GTEST_SKIP() << "shared data not available";
  const jl::io::SkeletonMotion m = jl::io::read_bvh(path->string());
  const auto map = jl::capture::SkeletonMap::detect(m);
  ASSERT_TRUE(map.has_value());
  std::vector<double> floor = jt::subject_motion(m, *map).floor;
  std::sort(floor.begin(), floor.end());
  EXPECT_LT(floor[floor.size() / 2], 0.02);
  EXPECT_LT(floor.back(), 0.05);
}

// On a real skeleton: the body at the subject's poses puts elbows and wrists within a few
// centimetres of the skeleton's (the clavicles move, the body's shoulders do not).
TEST(TrackingSubject, BodyFollowsARealSkeleton) {
  const auto path = jl::testing::data_file("bvh/bandai-namco/dataset-1_byebye_normal_001.bvh");
  if (!path) GTEST_SKIP() << "shared data not available";
  const jl::io::SkeletonMotion m = jl::io::read_bvh(path->string());
  const auto map = jl::capture::SkeletonMap::detect(m);
  ASSERT_TRUE(map.has_value());
  const jt::SubjectMotion s = jt::subject_motion(m, *map);
  ASSERT_EQ(s.poses.size(), static_cast<std::size_t>(m.frames()));
  EXPECT_GT(s.dimensions.upper_arm, 0.2);
  EXPECT_LT(s.dimensions.upper_arm, 0.35);
  EXPECT_LT(s.dimensions.pelvis_height, -0.3);
  std::vector<double> floor = s.floor;
  std::sort(floor.begin(), floor.end());
  EXPECT_LT(floor[floor.size() / 2], 0.02);
  EXPECT_LT(floor.back(), 0.05);
  // The same numbers through scored_joints.
  const jk::Body body = jk::upper_body(s.dimensions);
  const auto at = jt::scored_joints(body, s.poses[3]);
  double worst = 0.0;
  for (std::size_t k = 0; k < 4; ++k) worst = std::max(worst, (at[k] - s.joints[3][k]).norm());
  EXPECT_DOUBLE_EQ(worst, s.floor[3]);
}

// The summary's orientation errors see what joint positions cannot: a forearm twisted 100° off
// the truth (elbow and wrist in place) and a shoulder turned 30° off it.
TEST(TrackingScore, OrientationErrorsSeeWhatPositionsCannot) {
  jt::TrackerParams params;
  params.enforce_limits = false;  // limits reported only
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = tracker.body();
  const auto joint = [&](jk::BodyPose& p, const char* name) -> jk::JointState& { return joint_of(body, p, name); };
  const jk::BodyPose pose = arms_forward(body);
  jt::SequenceTruth truth;
  std::vector<jl::io::CloudFrame> clouds;
  jk::BodyPose off = pose;
  joint(off, "right_elbow").angles[1] += 100.0 * std::numbers::pi / 180.0;
  turn_about_x(body, off, "left_shoulder", 30.0 * std::numbers::pi / 180.0);
  for (int f = 0; f < 3; ++f) add_frame(tracker, f, pose, off, 20 + static_cast<std::uint64_t>(f), clouds, truth);
  const jt::TrackRun run = jt::track_sequence(tracker, pose, clouds, &truth);
  const jt::TrackSummary& s = run.summary;
  EXPECT_LT(s.elbow_error_mm, 10.0);
  EXPECT_LT(s.wrist_error_mm, 15.0);
  EXPECT_NEAR(s.twist_error_deg, 50.0, 5.0);   // 100° on one elbow of two
  EXPECT_EQ(s.over_twisted, 3);                // that elbow in every frame
  EXPECT_NEAR(s.shoulder_error_deg, 15.0, 3.0);  // 30° on one shoulder of two
}


// An arm straightening into its limit: the constant-velocity prediction runs past the limit once
// the tracked elbow stops there, and that start must be projected; the prediction within the
// limits shortens the arm's share of the velocity instead, so no start needs projecting and
// every frame stays valid.
TEST(TrackingPrediction, WithinLimitsStopsThePredictionAtTheLimit) {
  jt::TrackerParams params;
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = tracker.body();
  const auto joint = [&](jk::BodyPose& p, const char* name) -> jk::JointState& { return joint_of(body, p, name); };
  jk::BodyPose pose = arms_forward(body);
  ASSERT_TRUE(tracker.valid(pose));
  jt::SequenceTruth truth;
  std::vector<jl::io::CloudFrame> clouds;
  for (int f = 0; f < 10; ++f) {
    jk::BodyPose at = pose;
    joint(at, "right_elbow").angles[0] = (60.0 - 12.0 * f) * std::numbers::pi / 180.0;  // to −48°
    add_frame(tracker, f, at, at, 40 + static_cast<std::uint64_t>(f), clouds, truth);
  }
  ASSERT_FALSE(tracker.valid(truth.poses.back()));  // the data runs past the limit
  const jt::TrackRun straight = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kConstantVelocity);
  const jt::TrackRun within = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits);
  EXPECT_GT(straight.summary.start_projected_frames, 0);
  EXPECT_EQ(within.summary.start_projected_frames, 0);
  EXPECT_EQ(within.summary.invalid_frames, 0);
  EXPECT_EQ(within.summary.projected_frames, 0);
  EXPECT_EQ(straight.summary.invalid_frames, 0);
}


// Prediction::kTruth starts every frame at its true pose: each frame's fit is Tracker::fit from
// the truth; it needs the truth, and predict() refuses it. The constant-velocity step takes an
// angle the shorter way round: an elbow re-expressed a turn away has not spun.
TEST(TrackingPrediction, FromTheTruthEveryFrameAndAnglesTheShorterWayRound) {
  jt::TrackerParams params;
  params.enforce_limits = false;
  const jt::Tracker tracker(jt::upper_body_soft_body(), nullptr, params);
  const jk::Body& body = tracker.body();
  jk::BodyPose pose = arms_forward(body);
  jt::SequenceTruth truth;
  std::vector<jl::io::CloudFrame> clouds;
  for (int f = 0; f < 4; ++f) {
    jk::BodyPose at = pose;
    joint_of(body, at, "right_elbow").angles[0] = (40.0 + 15.0 * f) * std::numbers::pi / 180.0;
    add_frame(tracker, f, at, at, 60 + static_cast<std::uint64_t>(f), clouds, truth);
  }
  const jt::TrackRun run = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kTruth);
  ASSERT_EQ(run.frames.size(), 4u);
  for (std::size_t f = 0; f < 4; ++f) {
    const jt::FrameFit alone = tracker.fit(truth.poses[f], clouds[f].points);
    EXPECT_EQ(jk::difference(body, alone.pose, run.frames[f].fit.pose).norm(), 0.0) << f;
  }
  EXPECT_THROW((void)jt::track_sequence(tracker, truth.poses.front(), clouds, nullptr, jt::Prediction::kTruth), jl::InvalidInputError);
  EXPECT_THROW((void)jt::predict(tracker, pose, pose, jt::Prediction::kTruth), jl::InvalidInputError);
  // From 170° to −170° (the same as 190°): the next is predicted at −150°, not at −510°.
  jk::BodyPose before = pose, last = pose;
  joint_of(body, before, "right_elbow").angles[1] = 170.0 * std::numbers::pi / 180.0;
  joint_of(body, last, "right_elbow").angles[1] = -170.0 * std::numbers::pi / 180.0;
  jk::BodyPose next = jt::predict(tracker, before, last, jt::Prediction::kConstantVelocity);
  EXPECT_NEAR(joint_of(body, next, "right_elbow").angles[1], -150.0 * std::numbers::pi / 180.0, 1e-12);
}

// The prediction within the limits, pose by pose: an arm straightening into its limit is// The prediction within the limits, pose by pose: an arm straightening into its limit is
// stopped within 1/128 of its step before the limit, while the root, the other joints and an
// arm moving freely keep the constant-velocity step; without enforcement it is that step.
TEST(TrackingPrediction, WithinLimitsShortensOnlyTheArmThatWouldLeave) {
  const auto model = jl::testing::synthetic_arm_model();
  const jt::Tracker tracker(jt::upper_body_soft_body(), model);
  const jk::Body& body = tracker.body();
  const auto joint = [&](jk::BodyPose& p, const char* name) -> jk::JointState& { return joint_of(body, p, name); };
  const auto at = [&](const jk::BodyPose& p, const char* name) -> const jk::JointState& {
    return p.joints[static_cast<std::size_t>(body.index(name))];
  };
  constexpr double kDeg = std::numbers::pi / 180.0;
  jk::BodyPose last = arms_forward(body);
  joint(last, "right_elbow").angles[0] = 10.0 * kDeg;
  jk::BodyPose before = last;
  before.root_translation += Eigen::Vector3d(-0.05, 0.0, 0.02);
  joint(before, "right_elbow").angles[0] = 40.0 * kDeg;  // straightening by 30° a frame
  joint(before, "left_elbow").angles[0] += 5.0 * kDeg;   // the left arm bends a little
  joint(before, "left_shoulder").rotation = joint(last, "left_shoulder").rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()));
  joint(before, "right_wrist").angles[0] += 0.1;
  ASSERT_TRUE(tracker.valid(last));

  const jk::BodyPose plain = jt::predict(tracker, before, last, jt::Prediction::kConstantVelocity);
  const jk::BodyPose within = jt::predict(tracker, before, last, jt::Prediction::kWithinLimits);
  ASSERT_FALSE(tracker.valid(plain));  // the right elbow at −20°
  EXPECT_TRUE(tracker.valid(within));
  // The right elbow stops part-way, just before its limit.
  const double a_last = at(last, "right_elbow").angles[0], a_plain = at(plain, "right_elbow").angles[0];
  const double t = (at(within, "right_elbow").angles[0] - a_last) / (a_plain - a_last);
  EXPECT_GT(t, 0.0);
  EXPECT_LT(t, 1.0);
  jk::BodyPose longer = within;
  joint(longer, "right_elbow").angles[0] = a_last + (t + 1.0 / 128.0) * (a_plain - a_last);
  EXPECT_FALSE(tracker.valid(longer));
  // Everything else moves as the constant-velocity step does.
  EXPECT_EQ(within.root_translation, plain.root_translation);
  for (int j = 0; j < body.size(); ++j) {
    const std::string name = body.joint(j).name;
    if (name == "right_elbow" || name == "right_shoulder") continue;
    const jk::JointState& a = within.joints[static_cast<std::size_t>(j)];
    const jk::JointState& b = plain.joints[static_cast<std::size_t>(j)];
    EXPECT_TRUE(a.rotation.isApprox(b.rotation, 1e-15)) << name;
    EXPECT_EQ(a.angles, b.angles) << name;
  }
  // The right shoulder did not move between the two frames: it stays.
  EXPECT_TRUE(at(within, "right_shoulder").rotation.isApprox(at(last, "right_shoulder").rotation, 1e-15));
  // The left arm moved freely: it keeps its whole step (checked above), which is not zero.
  EXPECT_FALSE(at(within, "left_shoulder").rotation.isApprox(at(last, "left_shoulder").rotation, 1e-6));
  // The previous result, and without enforcement the plain step.
  const jk::BodyPose previous = jt::predict(tracker, before, last, jt::Prediction::kPrevious);
  EXPECT_EQ(at(previous, "right_elbow").angles, at(last, "right_elbow").angles);
  jt::TrackerParams free_params;
  free_params.enforce_limits = false;
  const jt::Tracker free(jt::upper_body_soft_body(), model, free_params);
  const jk::BodyPose unlimited = jt::predict(free, before, last, jt::Prediction::kWithinLimits);
  EXPECT_EQ(at(unlimited, "right_elbow").angles, at(plain, "right_elbow").angles);
}

// Several starts per frame (track_sequence's `starts`): an arm swings faster and faster and
// stops dead. From the frame it stops, the constant-velocity prediction starts the arm a whole
// step past the data; the previous result, the second start, starts it where it is. One start
// loses the arm; with three the fit whose fit_score is lowest is kept, and that is the arm where
// the data is. The limits are not enforced: the swing leaves the synthetic model's valid set,
// and without enforcement the third start is the first, so two fits are made per frame.
TEST(TrackingStarts, TheBestOfSeveralStartsHoldsAnArmThatStopped) {
  jt::TrackerParams params;
  params.enforce_limits = false;  // the starts alone
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = tracker.body();
  jk::BodyPose pose = arms_forward(body);
  jt::SequenceTruth truth;
  std::vector<jl::io::CloudFrame> clouds;
  // The swing's angle per frame (degrees): faster and faster, then still.
  const std::vector<double> angles{0, 12, 30, 54, 84, 84, 84, 84, 84};
  const int kFrames = static_cast<int>(angles.size());
  constexpr int kStop = 5;  // the first frame at rest
  for (int f = 0; f < kFrames; ++f) {
    jk::BodyPose at = pose;
    const double swing = angles[static_cast<std::size_t>(f)] * std::numbers::pi / 180.0;
    turn_about_x(body, at, "right_shoulder", swing);
    add_frame(tracker, f, at, at, 60 + static_cast<std::uint64_t>(f), clouds, truth);
  }
  const jt::TrackRun one = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 1);
  const jt::TrackRun three = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 3);
  EXPECT_EQ(one.summary.restarted_frames, 0);
  for (const jt::TrackedFrame& f : one.frames) EXPECT_EQ(f.start, 0);
  EXPECT_GT(three.summary.restarted_frames, 0);
  double worst_one = 0.0, worst_three = 0.0;
  for (int f = kStop; f < kFrames; ++f) {
    worst_one = std::max(worst_one, one.frames[static_cast<std::size_t>(f)].max_error);
    worst_three = std::max(worst_three, three.frames[static_cast<std::size_t>(f)].max_error);
  }
  // Up to the stop the prediction's fit was kept in both runs; at the stop, the previous result's.
  for (int f = 0; f < kStop; ++f) EXPECT_EQ(three.frames[static_cast<std::size_t>(f)].start, 0) << f;
  EXPECT_EQ(three.frames[kStop].start, 1);
  EXPECT_GT(worst_one, 0.10);   // lost: a joint more than 10 cm off
  EXPECT_LT(worst_three, 0.03);
  EXPECT_THROW((void)jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 4),
               jl::InvalidInputError);
  EXPECT_THROW((void)jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 0),
               jl::InvalidInputError);
}

// fit_score: a fit that explains fewer points scores worse even at a lower cost, by the robust
// scale squared per point it dropped; non-finite points count as dropped (the same for every fit
// of a cloud); a NaN cost scores +∞.
TEST(TrackingStarts, FitScoreChargesEveryDroppedPoint) {
  jt::TrackerParams params;
  params.robust.scale = 0.03;
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  jt::FrameFit holds, lost;
  holds.cost = 0.50;
  holds.inliers = 1000;
  lost.cost = 0.30;  // lower, but 300 points dropped
  lost.inliers = 700;
  EXPECT_DOUBLE_EQ(jt::fit_score(tracker, holds, 1000), 0.50);
  EXPECT_NEAR(jt::fit_score(tracker, lost, 1000), 0.30 + 300 * 0.0009, 1e-12);
  EXPECT_LT(jt::fit_score(tracker, holds, 1000), jt::fit_score(tracker, lost, 1000));
  EXPECT_NEAR(jt::fit_score(tracker, holds, 1010), 0.50 + 10 * 0.0009, 1e-12);  // 10 non-finite points
  params.robust.scale = 0.01;  // a tighter scale charges less per point: now the lost fit wins
  const jt::Tracker tight(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  EXPECT_GT(jt::fit_score(tight, holds, 1000), jt::fit_score(tight, lost, 1000));
  jt::FrameFit broken = holds;
  broken.cost = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(jt::fit_score(tracker, broken, 1000), std::numeric_limits<double>::infinity());
}

// search_limbs: an arm whose prediction is 45° off its points is put back near them; the other
// arm, already at its points, and every joint outside the limited chains stay as they were; at
// the truth nothing moves; bad parameters are refused.
TEST(TrackingLimbSearch, PutsAnArmThatJumpedBackNearItsPoints) {
  for (const jt::Attachment attachment : {jt::Attachment::kSum, jt::Attachment::kNearestSegment}) {
    SCOPED_TRACE(attachment == jt::Attachment::kSum ? "sum" : "nearest segment");
    jt::TrackerParams params;
    params.enforce_limits = false;
    jt::SoftBodyParams soft;
    soft.attachment = attachment;
    const jt::Tracker tracker(jt::upper_body_soft_body({}, {}, soft), jl::testing::synthetic_arm_model(), params);
    const jk::Body& body = tracker.body();
    jk::BodyPose truth = arms_forward(body);
    // A quaternion of norm 2 (a pose may hold any non-zero one; kinematics normalises it), which
    // retract would normalise: it must come back bit for bit all the same.
    joint_of(body, truth, "left_shoulder").rotation.coeffs() *= 2.0;
    const Eigen::Matrix3Xd cloud = jt::skin_points(tracker.soft_body(), truth, 1500, 81);
    jk::BodyPose predicted = truth;
    turn_about_x(body, predicted, "right_shoulder", 0.785);
    const jk::BodyPose found = jt::search_limbs(tracker, predicted, cloud);
    const std::array<Eigen::Vector3d, 4> want = jt::scored_joints(body, truth);
    const std::array<Eigen::Vector3d, 4> before = jt::scored_joints(body, predicted);
    const std::array<Eigen::Vector3d, 4> after = jt::scored_joints(body, found);
    // kScoredJoints: right elbow, right wrist, left elbow, left wrist.
    for (std::size_t k = 0; k < 2; ++k) {
      EXPECT_GT((before[k] - want[k]).norm(), 0.15) << k;
      EXPECT_LT((after[k] - want[k]).norm(), 0.4 * (before[k] - want[k]).norm()) << k;
    }
    for (int j = 0; j < body.size(); ++j) {
      const std::string& name = body.joint(j).name;
      if (name == "right_shoulder" || name == "right_elbow") continue;
      const auto u = static_cast<std::size_t>(j);
      EXPECT_EQ(found.joints[u].rotation.coeffs(), predicted.joints[u].rotation.coeffs()) << name;
      EXPECT_EQ(found.joints[u].angles, predicted.joints[u].angles) << name;
    }
    EXPECT_EQ(found.root_translation, predicted.root_translation);
    // Deterministic, and nothing moves at the truth.
    const jk::BodyPose again = jt::search_limbs(tracker, predicted, cloud);
    for (std::size_t j = 0; j < found.joints.size(); ++j) EXPECT_EQ(again.joints[j].rotation.coeffs(), found.joints[j].rotation.coeffs());
    const jk::BodyPose still = jt::search_limbs(tracker, truth, cloud);
    for (std::size_t j = 0; j < truth.joints.size(); ++j) {
      EXPECT_EQ(still.joints[j].rotation.coeffs(), truth.joints[j].rotation.coeffs()) << j;
      EXPECT_EQ(still.joints[j].angles, truth.joints[j].angles) << j;
    }
    jt::LimbSearch strict;
    strict.threshold = 1e9;  // no candidate is that much better: the start comes back
    const jk::BodyPose kept = jt::search_limbs(tracker, predicted, cloud, strict);
    for (std::size_t j = 0; j < predicted.joints.size(); ++j) EXPECT_EQ(kept.joints[j].rotation.coeffs(), predicted.joints[j].rotation.coeffs());
    for (const jt::LimbSearch bad : {jt::LimbSearch{0.0}, jt::LimbSearch{2.0}, jt::LimbSearch{0.4, 0}, jt::LimbSearch{0.4, 4, 0},
                                     jt::LimbSearch{0.4, 4, 600, -1.0}, jt::LimbSearch{0.4, 4, 600, std::nan("")}}) {
      EXPECT_THROW((void)jt::search_limbs(tracker, predicted, cloud, bad), jl::InvalidInputError);
    }
  }
}

// A cloud of the hand alone (points at least 5 cm beyond the wrist) draws the arm to it. (The
// forearm's field reaches there too, so this does not prove that the hand's field moves with
// the arm.) An elbow off alone is corrected at the elbow, the shoulder kept: the start is among
// the shoulder's candidates that the elbow's are made from.
TEST(TrackingLimbSearch, HandPointsAloneDrawTheArmAndAnElbowOffAloneMovesOnlyTheElbow) {
  jt::TrackerParams params;
  params.enforce_limits = false;
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = tracker.body();
  const jk::BodyPose truth = arms_forward(body);
  const std::array<Eigen::Vector3d, 4> want = jt::scored_joints(body, truth);
  const Eigen::Matrix3Xd skin = jt::skin_points(tracker.soft_body(), truth, 6000, 83);
  jk::BodyData kin;
  jk::forward_kinematics(body, truth, kin);
  const Eigen::Vector3d wrist = kin.frames[static_cast<std::size_t>(body.index("right_wrist"))].origin;
  const Eigen::Vector3d elbow = kin.frames[static_cast<std::size_t>(body.index("right_elbow"))].origin;
  std::vector<Eigen::Index> hand;
  for (Eigen::Index i = 0; i < skin.cols(); ++i) {
    // At least 5 cm beyond the wrist along the forearm: the hand's, out of the forearm's reach.
    if ((skin.col(i) - wrist).norm() < 0.2 && (skin.col(i) - wrist).dot((wrist - elbow).normalized()) > 0.05) hand.push_back(i);
  }
  ASSERT_GT(hand.size(), 30u);
  Eigen::Matrix3Xd cloud(3, static_cast<Eigen::Index>(hand.size()));
  for (std::size_t k = 0; k < hand.size(); ++k) cloud.col(static_cast<Eigen::Index>(k)) = skin.col(hand[k]);
  jk::BodyPose predicted = truth;
  turn_about_x(body, predicted, "right_shoulder", 0.785);
  const jk::BodyPose found = jt::search_limbs(tracker, predicted, cloud);
  const double before = (jt::scored_joints(body, predicted)[1] - want[1]).norm();
  EXPECT_LT((jt::scored_joints(body, found)[1] - want[1]).norm(), 0.5 * before);  // the right wrist
  // The elbow alone off by 45° of flexion.
  jk::BodyPose bent = truth;
  joint_of(body, bent, "right_elbow").angles[0] += 0.785;
  const jk::BodyPose fixed = jt::search_limbs(tracker, bent, jt::skin_points(tracker.soft_body(), truth, 1500, 84));
  const auto shoulder = static_cast<std::size_t>(body.index("right_shoulder"));
  EXPECT_EQ(fixed.joints[shoulder].rotation.coeffs(), bent.joints[shoulder].rotation.coeffs());
  EXPECT_LT((jt::scored_joints(body, fixed)[1] - want[1]).norm(), 0.5 * (jt::scored_joints(body, bent)[1] - want[1]).norm());
}

// With the limits enforced the search scores only candidates whose arm is valid: points of an
// elbow bent backwards past the model's limit draw the unconstrained search past it, while the
// constrained one stays valid.
TEST(TrackingLimbSearch, WithLimitsOnlyValidArmsAreCandidates) {
  jt::TrackerParams params;
  const jt::Tracker limited(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  params.enforce_limits = false;
  const jt::Tracker free(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = limited.body();
  jk::BodyPose truth = arms_forward(body);
  joint_of(body, truth, "right_elbow").angles[0] = -50.0 * std::numbers::pi / 180.0;
  ASSERT_FALSE(limited.valid(truth));
  jk::BodyPose predicted = truth;
  joint_of(body, predicted, "right_elbow").angles[0] = 40.0 * std::numbers::pi / 180.0;
  ASSERT_TRUE(limited.valid(predicted));
  const Eigen::Matrix3Xd cloud = jt::skin_points(limited.soft_body(), truth, 1500, 82);
  const jk::BodyPose in = jt::search_limbs(limited, predicted, cloud);
  const jk::BodyPose out = jt::search_limbs(free, predicted, cloud);
  EXPECT_TRUE(limited.valid(in));
  EXPECT_FALSE(limited.valid(out));
  const auto elbow = static_cast<std::size_t>(body.index("right_elbow"));
  const double a_in = in.joints[elbow].angles[0];
  const double a_out = out.joints[elbow].angles[0];
  EXPECT_LT(a_out, 0.0);  // bent backwards, towards the points
  EXPECT_LT(a_out, a_in);
}

// In a sequence, an arm that jumps 60° in one frame is lost from the prediction alone and held
// with the limb search's start, which is kept there (TrackedFrame::start 3).
TEST(TrackingLimbSearch, ASequenceKeepsTheSearchedStartWhereAnArmJumped) {
  jt::TrackerParams params;
  params.enforce_limits = false;
  const jt::Tracker tracker(jt::upper_body_soft_body(), jl::testing::synthetic_arm_model(), params);
  const jk::Body& body = tracker.body();
  const jk::BodyPose pose = arms_forward(body);
  jt::SequenceTruth truth;
  std::vector<jl::io::CloudFrame> clouds;
  constexpr int kJump = 3;
  for (int f = 0; f < 6; ++f) {
    jk::BodyPose at = pose;
    const double swing = f >= kJump ? 60.0 * std::numbers::pi / 180.0 : 0.0;
    turn_about_x(body, at, "right_shoulder", swing);
    add_frame(tracker, f, at, at, 90 + static_cast<std::uint64_t>(f), clouds, truth);
  }
  const jt::TrackRun plain = jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 1);
  const jt::TrackRun searched =
      jt::track_sequence(tracker, truth.poses.front(), clouds, &truth, jt::Prediction::kWithinLimits, 1, jt::LimbSearch{});
  EXPECT_GT(plain.frames[kJump].max_error, 0.10);
  EXPECT_EQ(plain.summary.searched_frames, 0);
  EXPECT_EQ(searched.frames[kJump].start, 3);
  EXPECT_GE(searched.summary.searched_frames, searched.summary.restarted_frames);
  for (std::size_t f = 0; f < searched.frames.size(); ++f) EXPECT_LT(searched.frames[f].max_error, 0.03) << f;
  EXPECT_GT(searched.summary.restarted_frames, 0);
  // A bad search is refused before any frame, even where no frame would search.
  const std::vector<jl::io::CloudFrame> one(clouds.begin(), clouds.begin() + 1);
  jt::SequenceTruth first = truth;
  first.frames.resize(1);
  first.poses.resize(1);
  first.joints.resize(1);
  first.floor.resize(1);
  jt::LimbSearch bad;
  bad.keep = 0;
  EXPECT_THROW((void)jt::track_sequence(tracker, truth.poses.front(), one, &first, jt::Prediction::kWithinLimits, 1, bad),
               jl::InvalidInputError);
}

}  // namespace

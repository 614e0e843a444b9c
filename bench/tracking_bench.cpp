// Benchmarks of the tracker (tracking/soft_body.hpp, tracking/tracker.hpp, issue 6): the soft
// body's residuals and Jacobian, one per-frame fit with and without the joint limits, and a
// whole benchmark sequence from a file.
//
//   ./build/bench/jointlimits_bench --benchmark_filter='SoftBody|TrackFrame'
//
// Synthetic frames: both arms posed valid by the synthetic subject (elbow flexion 40°–120°, the
// body 2 m in front of the origin), 3,000 points on the default soft body's skin
// (tracking::skin_points) plus isotropic Gaussian noise of σ = 1 cm per axis. A fit starts from
// the true pose perturbed by up to ±5° per joint coordinate and 2 cm of root translation (the
// root's rotation unperturbed, as in tests/tracking/tracker_test.cpp). 16 such frames are cycled.
//
// BM_LimbSearch times the limb search (track --limb-search) alone on the same frames.
//
// BM_TrackFrameWithLimits − BM_TrackFrameNoLimits is what the limits cost per frame: the no-limits
// case has no model at all (its validity is checked against the model after the timing);
// BM_TrackFrameLimitsReported has the model but does not enforce it (the checks at the result only).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "jointlimits/core/random.hpp"
#include "jointlimits/io/point_cloud.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/tracking/sequence.hpp"
#include "jointlimits/tracking/soft_body.hpp"
#include "jointlimits/tracking/subject.hpp"
#include "jointlimits/tracking/tracker.hpp"
#include "jointlimits/testing/models.hpp"

namespace jl = jointlimits;
namespace jk = jointlimits::kinematics;
namespace jt = jointlimits::tracking;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr int kPoints = 3000;
constexpr int kFrames = 16;
constexpr double kNoise = 0.01;  // metres, per axis

// Standard normal by Box–Muller (two draws).
double normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - jl::random::uniform01(rng);  // (0, 1]
  const double u2 = jl::random::uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

std::shared_ptr<const jl::limits::JointLimitModel> arm_model() { return jl::testing::synthetic_arm_model(); }

// Both arms valid for the synthetic subject, elbows bent 40°–120°, the body 2 m in front.
jk::BodyPose valid_pose(const jk::Body& body, std::uint64_t seed) {
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(seed);
  jk::BodyPose pose = body.neutral_pose();
  pose.root_translation = Eigen::Vector3d(0.1, 1.3, 2.0);
  for (const std::string side : {"right", "left"}) {
    jl::synthetic::ArmPose a = arm.sample_valid(rng);
    while (a.elbow[0] < 40.0 * kDeg || a.elbow[0] > 120.0 * kDeg) a = arm.sample_valid(rng);
    pose.joints[static_cast<std::size_t>(body.index(side + "_shoulder"))].rotation = a.shoulder;
    pose.joints[static_cast<std::size_t>(body.index(side + "_elbow"))].angles = a.elbow;
  }
  return pose;
}

// Every joint coordinate moved by U(−angle, angle), the root by `shift` in a random direction.
jk::BodyPose perturbed(const jk::Body& body, const jk::BodyPose& pose, double angle, double shift, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Eigen::VectorXd delta(body.dof());
  for (int k = 0; k < body.dof(); ++k) delta[k] = angle * jl::random::uniform(rng, -1.0, 1.0);
  delta.head<3>() = shift * jl::random::uniform_unit_vector(rng);
  delta.segment<3>(3).setZero();
  return jk::retract(body, pose, delta);
}

Eigen::Matrix3Xd noisy_skin(const jt::SoftBody& body, const jk::BodyPose& pose, std::uint64_t seed) {
  Eigen::Matrix3Xd points = jt::skin_points(body, pose, kPoints, seed);
  std::mt19937_64 rng(seed ^ 0x5DEECE66Dull);
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    for (int a = 0; a < 3; ++a) points(a, i) += kNoise * normal(rng);
  }
  return points;
}

struct Frame {
  jk::BodyPose truth, start;
  Eigen::Matrix3Xd points;
};

const std::vector<Frame>& frames() {
  static const std::vector<Frame> f = [] {
    const jt::SoftBody body = jt::upper_body_soft_body();
    std::vector<Frame> out;
    for (int k = 0; k < kFrames; ++k) {
      const auto s = static_cast<std::uint64_t>(100 + 3 * k);
      Frame fr;
      fr.truth = valid_pose(body.body(), s);
      fr.start = perturbed(body.body(), fr.truth, 5.0 * kDeg, 0.02, s + 1);
      fr.points = noisy_skin(body, fr.truth, s + 2);
      out.push_back(std::move(fr));
    }
    return out;
  }();
  return f;
}

// Largest distance between an elbow or wrist of `a` and of `b` (metres).
double worst_joint_error(const jk::Body& body, const jk::BodyPose& a, const jk::BodyPose& b) {
  const auto pa = jt::scored_joints(body, a), pb = jt::scored_joints(body, b);
  double worst = 0.0;
  for (std::size_t k = 0; k < pa.size(); ++k) worst = std::max(worst, (pa[k] - pb[k]).norm());
  return worst;
}

void BM_SoftBodyEvaluate(benchmark::State& state) {
  const jt::SoftBody body = jt::upper_body_soft_body();
  const Frame& f = frames().front();
  jk::BodyData kin;
  jk::forward_kinematics(body.body(), f.truth, kin);
  jt::SoftBodyData data;
  body.prepare(kin, data);
  Eigen::VectorXd r(f.points.cols());
  Eigen::MatrixXd J(f.points.cols(), body.body().dof());  // column-major, as solver::Task
  for (auto _ : state) {
    body.evaluate(data, f.points, r, J);
    benchmark::DoNotOptimize(r.data());
    benchmark::DoNotOptimize(J.data());
    benchmark::ClobberMemory();
  }
  state.counters["points"] = static_cast<double>(f.points.cols());
  state.counters["dof"] = body.body().dof();
  state.counters["mean_abs_D"] = r.cwiseAbs().mean();
  state.counters["nonzero_rows"] = static_cast<double>((J.rowwise().squaredNorm().array() > 0.0).count());
  state.SetItemsProcessed(state.iterations() * f.points.cols());
}

// One Tracker::fit per benchmark iteration, cycling over the frames. `checker` scores validity.
void track_frames(benchmark::State& state, const jt::Tracker& tracker, const jt::Tracker& checker) {
  const std::vector<Frame>& fs = frames();
  std::vector<jt::FrameFit> last(fs.size());
  std::size_t i = 0;
  std::int64_t iterations = 0, fits = 0;
  for (auto _ : state) {
    const std::size_t k = i++ % fs.size();
    last[k] = tracker.fit(fs[k].start, fs[k].points);
    iterations += last[k].iterations;
    ++fits;
  }
  int valid = 0, seen = 0;
  double error = 0.0, worst = 0.0;
  for (std::size_t k = 0; k < fs.size() && k < static_cast<std::size_t>(fits); ++k) {
    ++seen;
    valid += checker.valid(last[k].pose) ? 1 : 0;
    const double e = worst_joint_error(tracker.body(), last[k].pose, fs[k].truth);
    error += e;
    worst = std::max(worst, e);
  }
  state.counters["points"] = static_cast<double>(fs.front().points.cols());
  state.counters["dof"] = tracker.body().dof();
  state.counters["iterations_per_frame"] = fits > 0 ? static_cast<double>(iterations) / static_cast<double>(fits) : 0.0;
  state.counters["valid_fraction"] = seen > 0 ? static_cast<double>(valid) / seen : 0.0;
  // Elbow/wrist error of each frame's last fit (frames cycled at least once), millimetres.
  state.counters["mean_error_mm"] = seen > 0 ? 1000.0 * error / seen : 0.0;
  state.counters["max_error_mm"] = 1000.0 * worst;
  state.SetItemsProcessed(fits);
}

void BM_TrackFrameNoLimits(benchmark::State& state) {
  jt::TrackerParams params;
  params.enforce_limits = false;
  const jt::Tracker tracker(jt::upper_body_soft_body(), nullptr, params);
  const jt::Tracker checker(jt::upper_body_soft_body(), arm_model(), params);
  track_frames(state, tracker, checker);
}

void BM_TrackFrameLimitsReported(benchmark::State& state) {
  jt::TrackerParams params;
  params.enforce_limits = false;
  const jt::Tracker tracker(jt::upper_body_soft_body(), arm_model(), params);
  track_frames(state, tracker, tracker);
}

void BM_TrackFrameWithLimits(benchmark::State& state) {
  const jt::Tracker tracker(jt::upper_body_soft_body(), arm_model(), jt::TrackerParams{});
  track_frames(state, tracker, tracker);
}

// One tracking::search_limbs (defaults, limits enforced) per iteration, cycling over the frames,
// from each frame's perturbed start with its right shoulder turned a further 45° about its x axis
// (an arm that moved beyond the fit's reach). Counters: the right elbow's and wrist's mean
// distance to the truth before and after the search.
void BM_LimbSearch(benchmark::State& state) {
  const jt::Tracker tracker(jt::upper_body_soft_body(), arm_model(), jt::TrackerParams{});
  const jk::Body& body = tracker.body();
  const std::vector<Frame>& fs = frames();
  const auto shoulder = static_cast<std::size_t>(body.index("right_shoulder"));
  std::vector<jk::BodyPose> starts;
  for (const Frame& f : fs) {
    jk::BodyPose s = f.start;
    s.joints[shoulder].rotation = s.joints[shoulder].rotation * Eigen::Quaterniond(Eigen::AngleAxisd(45.0 * kDeg, Eigen::Vector3d::UnitX()));
    starts.push_back(std::move(s));
  }
  std::vector<jk::BodyPose> found(fs.size());
  std::size_t i = 0;
  std::int64_t searches = 0;
  for (auto _ : state) {
    const std::size_t k = i++ % fs.size();
    found[k] = jt::search_limbs(tracker, starts[k], fs[k].points);
    ++searches;
  }
  double before = 0.0, after = 0.0;
  int seen = 0;
  for (std::size_t k = 0; k < fs.size() && k < static_cast<std::size_t>(searches); ++k) {
    const auto want = jt::scored_joints(body, fs[k].truth), from = jt::scored_joints(body, starts[k]), to = jt::scored_joints(body, found[k]);
    for (std::size_t j = 0; j < 2; ++j) {  // right elbow, right wrist
      before += (from[j] - want[j]).norm();
      after += (to[j] - want[j]).norm();
    }
    ++seen;
  }
  state.counters["points"] = static_cast<double>(fs.front().points.cols());
  state.counters["right_arm_error_before_mm"] = seen > 0 ? 1000.0 * before / (2 * seen) : 0.0;
  state.counters["right_arm_error_after_mm"] = seen > 0 ? 1000.0 * after / (2 * seen) : 0.0;
  state.SetItemsProcessed(searches);
}

// A sequence folder from `jointlimits stereo-sequence` (clouds.jlpc and subject.json) and a model
// with shoulder and elbow, run as `jointlimits track` runs them (the subject's dimensions, the
// soft body with Attachment::kNearestSegment, frame 0 started at its true pose, prediction within
// the limits, the default); argument limits 1 enforces the limits, 0 only reports them; starts as in
// track_sequence; search 1 adds the limb search's start (track_sequence's limb_search, defaults):
//   JOINTLIMITS_BENCH_SEQUENCE=seq JOINTLIMITS_BENCH_MODEL=model.json jointlimits_bench --benchmark_filter=TrackSequenceFile
void BM_TrackSequenceFile(benchmark::State& state) {
  const char* folder = std::getenv("JOINTLIMITS_BENCH_SEQUENCE");
  const char* model_path = std::getenv("JOINTLIMITS_BENCH_MODEL");
  if (folder == nullptr || model_path == nullptr) {
    state.SkipWithError("set JOINTLIMITS_BENCH_SEQUENCE to a folder from `jointlimits stereo-sequence` and JOINTLIMITS_BENCH_MODEL to a model");
    return;
  }
  struct Input {
    std::vector<jl::io::CloudFrame> clouds;
    jt::SequenceTruth truth;
    std::shared_ptr<const jl::limits::JointLimitModel> model;
    std::string error;
  };
  static const Input in = [&] {
    const std::filesystem::path dir(folder);
    Input i;
    try {
      i.clouds = jl::io::read_cloud_sequence((dir / "clouds.jlpc").string());
      i.truth = jt::read_truth((dir / "subject.json").string());
      i.model = std::make_shared<const jl::limits::JointLimitModel>(jl::limits::load_model(model_path));
      if (i.clouds.empty() || i.truth.poses.empty()) i.error = std::string(folder) + ": the sequence has no frame";
    } catch (const std::exception& e) {
      i.error = e.what();
    }
    return i;
  }();
  if (!in.error.empty()) {
    state.SkipWithError(in.error.c_str());
    return;
  }
  jt::TrackerParams params;
  params.enforce_limits = state.range(0) != 0;
  // The body as `jointlimits track` builds it, its trunk fitted (not timed).
  const jt::Tracker tracker(jt::sequence_body(in.truth, in.clouds, true).body, in.model, params);
  const jt::SequenceTruth* truth = in.clouds.size() == in.truth.frames.size() ? &in.truth : nullptr;
  jt::TrackRun run;
  double ms = 0.0;
  std::int64_t frames_run = 0;
  for (auto _ : state) {
    run = jt::track_sequence(tracker, in.truth.poses.front(), in.clouds, truth, jt::Prediction::kWithinLimits,
                             static_cast<int>(state.range(1)),
                             state.range(2) != 0 ? std::optional<jt::LimbSearch>(jt::LimbSearch{}) : std::nullopt);
    ms += run.summary.mean_ms * run.summary.frames;
    frames_run += run.summary.frames;
  }
  const jt::TrackSummary& s = run.summary;
  state.counters["frames"] = s.frames;
  state.counters["points"] = static_cast<double>(in.clouds.front().points.cols());
  state.counters["dof"] = tracker.body().dof();
  state.counters["ms_per_frame"] = frames_run > 0 ? ms / static_cast<double>(frames_run) : 0.0;
  state.counters["iterations_per_frame"] = s.mean_iterations;
  state.counters["restarted"] = s.restarted_frames;
  state.counters["valid_fraction"] = s.frames > 0 ? 1.0 - static_cast<double>(s.invalid_frames) / s.frames : 0.0;
  if (truth != nullptr) {
    state.counters["elbow_error_mm"] = s.elbow_error_mm;
    state.counters["wrist_error_mm"] = s.wrist_error_mm;
    state.counters["failures"] = s.failures;
  }
  state.SetItemsProcessed(frames_run);
}

}  // namespace

BENCHMARK(BM_SoftBodyEvaluate)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TrackFrameNoLimits)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackFrameLimitsReported)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackFrameWithLimits)->Unit(benchmark::kMillisecond);
// starts: track_sequence's starts per frame (fitted in parallel on the hardware threads; pin the
// benchmark to one core, `taskset -c 1`, for the one-core cost).
BENCHMARK(BM_LimbSearch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackSequenceFile)
    ->ArgNames({"limits", "starts", "search"})
    ->Args({0, 1, 0})
    ->Args({1, 1, 0})
    ->Args({0, 3, 0})
    ->Args({1, 3, 0})
    ->Args({0, 1, 1})
    ->Args({1, 1, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// Projection onto the valid set (solver/projection.hpp): one invalid arm pose → the nearest
// valid one, on one core. Poses: uniform random shoulder rotations with elbow angles uniform in
// [−180°, 180°)², the protocol of issue 5 (`jointlimits synth --kind uniform-all`).
#include <benchmark/benchmark.h>

#include <string>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>

#include "jointlimits/core/random.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/solver/projection.hpp"
#include "jointlimits/synthetic/arm.hpp"

namespace jl = jointlimits;

namespace {

using ArmPoses = std::vector<std::vector<jl::limits::JointPose>>;

ArmPoses uniform_arm_poses(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  ArmPoses out;
  for (std::size_t i = 0; i < n; ++i) {
    out.push_back({jl::limits::JointPose::of_rotation(jl::random::uniform_rotation(rng)),
                   jl::limits::JointPose::of_angles(jl::random::uniform(rng, -std::numbers::pi, std::numbers::pi),
                                                    jl::random::uniform(rng, -std::numbers::pi, std::numbers::pi))});
  }
  return out;
}

// The 10,000 uniform poses, drawn once.
const ArmPoses& uniform_poses() {
  static const ArmPoses poses = uniform_arm_poses(10000, 42);
  return poses;
}

// The counters every projection benchmark reports, over the invalid poses of one pass.
struct Tally {
  std::int64_t invalid = 0, made = 0, iterations = 0, converged = 0;
  double moved = 0.0, largest = 0.0;
  void add(const jl::solver::FrameProjection& r, double m) {
    ++invalid;
    made += r.made_valid ? 1 : 0;
    iterations += r.iterations;
    converged += r.outcome == jl::solver::Outcome::kConverged ? 1 : 0;
    moved += m;
    largest = std::max(largest, m);
  }
  // Time per projected (invalid) pose; the valid ones (a check each) are included in the time.
  void report(benchmark::State& state) const {
    constexpr double kDeg = 180.0 / std::numbers::pi;
    const auto n = static_cast<double>(invalid);
    state.counters["invalid"] = n;
    state.counters["made_valid_fraction"] = invalid > 0 ? static_cast<double>(made) / n : 1.0;
    state.counters["mean_iterations"] = invalid > 0 ? static_cast<double>(iterations) / n : 0.0;
    state.counters["converged_fraction"] = invalid > 0 ? static_cast<double>(converged) / n : 1.0;
    state.counters["mean_moved_deg"] = invalid > 0 ? moved / n * kDeg : 0.0;
    state.counters["max_moved_deg"] = largest * kDeg;
    state.SetItemsProcessed(state.iterations() * invalid);
  }
};

// Projects `poses` in turn (or the first `first` of them, `repeats` times over), each `each`
// times in a row; reports per invalid pose (all its `each` projections).
void project_each(benchmark::State& state, const jl::limits::JointLimitModel& model, const ArmPoses& poses, jl::solver::StepRule rule,
                  bool refine, std::size_t first, int repeats = 1, int seed_candidates = jl::solver::ProjectionParams{}.seed_candidates,
                  int each = 1) {
  first = std::min(first, poses.size());
  jl::solver::ProjectionParams params;
  params.rule = rule;
  params.refine = refine;
  params.seed_candidates = seed_candidates;
  const jl::solver::Projector proj(model, {"shoulder", "elbow"}, params);
  Tally tally;
  for (auto _ : state) {
    tally = {};
    for (int rep = 0; rep < repeats; ++rep) {
      for (std::size_t i = 0; i < first; ++i) {
        for (int k = 1; k < each; ++k) benchmark::DoNotOptimize(proj.project(poses[i]));
        const auto r = proj.project(poses[i]);
        if (!r.was_valid) tally.add(r, std::hypot(r.moved[0], r.moved[1]));
      }
    }
  }
  tally.report(state);
}

// The 10,000 uniform poses.
void project_all(benchmark::State& state, const jl::limits::JointLimitModel& model, jl::solver::StepRule rule, bool refine,
                 std::size_t first = 10000, int repeats = 1, int seed_candidates = jl::solver::ProjectionParams{}.seed_candidates) {
  project_each(state, model, uniform_poses(), rule, refine, first, repeats, seed_candidates);
}

const jl::limits::JointLimitModel& synthetic_model() {
  static const jl::limits::JointLimitModel model = [] {
    const jl::synthetic::SyntheticArm arm;
    jl::limits::LearnOptions o;
    o.couplings = {{"shoulder", "elbow"}};
    return jl::limits::learn_model({arm.sweep(200000, 1)}, o);
  }();
  return model;
}

void BM_ProjectUniformSynthetic(benchmark::State& state) {
  project_all(state, synthetic_model(), jl::solver::StepRule::kPriority, true);
}
// The first 10 poses, 1,000 times over: what a projection costs when the model data it reads stays
// in the core's caches. The difference from BM_ProjectUniformSynthetic is the memory's share.
void BM_ProjectUniformSyntheticCacheResident(benchmark::State& state) {
  project_all(state, synthetic_model(), jl::solver::StepRule::kPriority, true, 10, 1000);
}
// Each pose projected twice in a row: the second projection finds the model data it reads in the
// caches, so (this − BM_ProjectUniformSynthetic) is a warm projection's cost, on the same work.
void BM_ProjectUniformSyntheticTwice(benchmark::State& state) {
  project_each(state, synthetic_model(), uniform_poses(), jl::solver::StepRule::kPriority, true, uniform_poses().size(), 1,
               jl::solver::ProjectionParams{}.seed_candidates, 2);
}
void BM_ProjectUniformSyntheticSimpleStep(benchmark::State& state) {
  project_all(state, synthetic_model(), jl::solver::StepRule::kSimple, true);
}
// Fewer seed candidates (`project --seeds N`): the time against the displacement.
void BM_ProjectUniformSyntheticSeeds(benchmark::State& state) {
  project_all(state, synthetic_model(), jl::solver::StepRule::kPriority, true, 10000, 1, static_cast<int>(state.range(0)));
}
void BM_ProjectUniformSyntheticSeedOnly(benchmark::State& state) {
  project_all(state, synthetic_model(), jl::solver::StepRule::kPriority, false);
}

// Poses near the valid set, what a tracker or a noisy recording hands over: 10,000 valid poses of
// the synthetic subject (a sweep of its own, seed 7), the shoulder turned by up to 20° about a
// random axis and each elbow angle moved by up to ±20°, uniformly; the ones still valid cost a
// check each.
void BM_ProjectNearSynthetic(benchmark::State& state) {
  static const ArmPoses poses = [] {
    const jl::io::PoseTable t = jl::synthetic::SyntheticArm().sweep(10000, 7);
    std::mt19937_64 rng(8);
    constexpr double kMax = 20.0 * std::numbers::pi / 180.0;
    ArmPoses out;
    for (Eigen::Index f = 0; f < 10000; ++f) {
      const Eigen::Vector3d axis = jl::random::uniform_rotation(rng) * Eigen::Vector3d::UnitX();
      const Eigen::Quaterniond turn(Eigen::AngleAxisd(jl::random::uniform(rng, 0.0, kMax), axis));
      const Eigen::Vector2d a = t.joints[1].values.col(f);
      out.push_back({jl::limits::JointPose::of_rotation(t.joints[0].quaternion(f) * turn),
                     jl::limits::JointPose::of_angles(a[0] + jl::random::uniform(rng, -kMax, kMax), a[1] + jl::random::uniform(rng, -kMax, kMax))});
    }
    return out;
  }();
  project_each(state, synthetic_model(), poses, jl::solver::StepRule::kPriority, true, poses.size());
}

// The model of JOINTLIMITS_BENCH_MODEL, or nullptr after marking the benchmark skipped.
const jl::limits::JointLimitModel* model_file(benchmark::State& state) {
  const char* path = std::getenv("JOINTLIMITS_BENCH_MODEL");
  if (path == nullptr) {
    state.SkipWithError("set JOINTLIMITS_BENCH_MODEL to a model file with shoulder and elbow");
    return nullptr;
  }
  static std::string error;
  static const jl::limits::JointLimitModel model = [&] {
    try {
      return jl::limits::load_model(path);
    } catch (const std::exception& e) {
      error = e.what();
      return jl::limits::JointLimitModel{};
    }
  }();
  if (!error.empty()) {
    state.SkipWithError(error.c_str());
    return nullptr;
  }
  return &model;
}

// A model from a file, e.g. one learned from UI-PRMD (docs/solver.md), with the default 4 seed
// candidates and with 2 and 1:
//   JOINTLIMITS_BENCH_MODEL=uiprmd.json jointlimits_bench --benchmark_filter=ProjectUniformModelFile
void BM_ProjectUniformModelFile(benchmark::State& state) {
  if (const jl::limits::JointLimitModel* model = model_file(state)) {
    project_all(state, *model, jl::solver::StepRule::kPriority, true, 10000, 1, static_cast<int>(state.range(0)));
  }
}

// The same 10,000 poses as one pose table through solver::project_table on one thread, the way
// `jointlimits project` takes a file: the table's frames are projected in an order that keeps
// consecutive ones near each other (each frame's result is the one it gets alone).
void project_table_all(benchmark::State& state, const jl::limits::JointLimitModel& model) {
  static const jl::io::PoseTable table = [] {
    const ArmPoses& poses = uniform_poses();
    jl::io::PoseTable t;
    jl::io::PoseColumn shoulder{"shoulder", 3, Eigen::MatrixXd(4, 10000), 0};
    jl::io::PoseColumn elbow{"elbow", 2, Eigen::MatrixXd(2, 10000), 0};
    for (Eigen::Index f = 0; f < 10000; ++f) {
      t.frame.push_back(f);
      const Eigen::Quaterniond& q = poses[static_cast<std::size_t>(f)][0].rotation;
      shoulder.values.col(f) << q.w(), q.x(), q.y(), q.z();
      elbow.values.col(f) = poses[static_cast<std::size_t>(f)][1].angles.head<2>();
    }
    t.joints = {shoulder, elbow};
    return t;
  }();
  Tally tally;
  for (auto _ : state) {
    const jl::solver::TableProjection p = jl::solver::project_table(model, table, {}, 1);
    tally = {};
    for (Eigen::Index f = 0; f < 10000; ++f) {
      const jl::solver::FrameProjection& r = p.frames[static_cast<std::size_t>(f)];
      if (!r.was_valid) tally.add(r, std::hypot(p.moved(0, f), p.moved(1, f)));
    }
  }
  tally.report(state);  // the table's bookkeeping is in the time too
}
void BM_ProjectTableUniformSynthetic(benchmark::State& state) { project_table_all(state, synthetic_model()); }
void BM_ProjectTableUniformModelFile(benchmark::State& state) {
  if (const jl::limits::JointLimitModel* model = model_file(state)) project_table_all(state, *model);
}

// One solver step of the projection's refinement alone (solver::priority_step with the
// projection's settings), on problems like the ones it meets: the levels at each projected pose
// of the 10,000 uniform poses (the synthetic model; the limits, then the pull towards the
// input, solver::linearise_projection), about 9,500 problems on the limits' boundaries. They are
// the refinement's last linearisations, not its earlier iterates' nor the pull-backs' (which
// have no data level). Time per step; `active_rows`: the inequality rows held at the end of a
// step (the clamping passes, which only ever add a row, are one more).
void BM_PriorityStepProjection(benchmark::State& state) {
  static const std::vector<std::vector<jl::solver::Task>> problems = [] {
    const jl::solver::Projector proj(synthetic_model(), {"shoulder", "elbow"});
    std::vector<std::vector<jl::solver::Task>> out;
    for (const auto& pose : uniform_poses()) {
      const jl::solver::FrameProjection r = proj.project(pose);
      if (r.was_valid || !r.made_valid) continue;
      std::vector<jl::limits::JointPose> input = pose;
      input[0].rotation.normalize();  // as Projector::project does
      jl::solver::linearise_projection(proj.tasks(), r.poses, input, out.emplace_back());
    }
    return out;
  }();
  const jl::solver::SolverParams params = jl::solver::ProjectionParams::default_solver();
  const int n = problems.empty() ? 0 : static_cast<int>(problems.front().back().jacobian.cols());
  std::int64_t held = 0;
  for (auto _ : state) {
    held = 0;
    for (const auto& levels : problems) {
      const jl::solver::StepResult step = jl::solver::priority_step(levels, n, params);
      benchmark::DoNotOptimize(step.delta.data());
      for (std::size_t l = 0; l + 1 < step.levels.size(); ++l) held += step.levels[l].active_rows;
    }
  }
  const auto steps = static_cast<double>(problems.size());
  state.counters["problems"] = steps;
  state.counters["active_rows"] = steps > 0 ? static_cast<double>(held) / steps : 0.0;
  state.counters["per_step"] = benchmark::Counter(steps * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

}  // namespace

BENCHMARK(BM_ProjectUniformSynthetic)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformSyntheticCacheResident)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformSyntheticTwice)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformSyntheticSimpleStep)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformSyntheticSeeds)->ArgName("seeds")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformSyntheticSeedOnly)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectUniformModelFile)->ArgName("seeds")->Arg(4)->Arg(2)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectNearSynthetic)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectTableUniformSynthetic)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ProjectTableUniformModelFile)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_PriorityStepProjection)->Unit(benchmark::kMillisecond);

// Benchmarks of the implicit joint-limit field (issue: value and value + gradient per query,
// indexed against the naive sum, and learning time).
//
//   ./build/bench/jointlimits_bench --benchmark_filter=Field
//
// The shoulder field is learned from a range-of-motion sweep of the built-in synthetic subject.
// Queries mix held-out valid poses and Haar-uniform rotations (half each), so that both the
// dense interior and the empty outside are measured; 4096 queries are cycled.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "jointlimits/core/random.hpp"
#include "jointlimits/field/implicit_field.hpp"
#include "jointlimits/core/parallel.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/limits/model.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/solver/projection.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/synthetic/arm.hpp"

namespace jl = jointlimits;

namespace {

std::vector<Eigen::Vector3d> shoulder_points(std::size_t n, std::uint64_t seed) {
  const jl::synthetic::SyntheticArm arm;
  const jl::io::PoseTable t = arm.sweep(n, seed);
  std::vector<Eigen::Vector3d> pts(n);
  for (std::size_t i = 0; i < n; ++i) pts[i] = jl::rotation::embed(t.joints[0].quaternion(static_cast<Eigen::Index>(i)));
  return pts;
}

struct Fixture {
  jl::field::Field3 field;
  std::vector<Eigen::Quaterniond> queries;
  std::vector<Eigen::Vector3d> points;
  Fixture() {
    field = jl::field::Field3::learn(shoulder_points(100000, 1));
    const jl::synthetic::SyntheticArm arm;
    std::mt19937_64 rng(2);
    for (int i = 0; i < 4096; ++i) {
      const Eigen::Quaterniond q = i % 2 ? arm.sample_valid(rng).shoulder : jl::random::uniform_rotation(rng);
      queries.push_back(jl::rotation::canonicalize(q));
      points.push_back(jl::rotation::embed(q));
    }
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void annotate(benchmark::State& state, const Fixture& f) {
  state.counters["primitives"] = static_cast<double>(f.field.voxels().size());
  state.SetItemsProcessed(state.iterations());
}

void BM_FieldValueIndexed(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.field.value(f.points[i++ & 4095]));
  }
  annotate(state, f);
}

void BM_FieldValueNaive(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.field.value_naive(f.points[i++ & 4095]));
  }
  annotate(state, f);
}

void BM_FieldValueGradientIndexed(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.field.evaluate(f.points[i++ & 4095]));
  }
  annotate(state, f);
}

void BM_FieldValueGradientNaive(benchmark::State& state) {
  const Fixture& f = fixture();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.field.evaluate_naive(f.points[i++ & 4095]));
  }
  annotate(state, f);
}

// The user-facing query: quaternion in, canonicalised, value and tangent gradient out.
void BM_JointEvaluateQuaternion(benchmark::State& state) {
  const Fixture& f = fixture();
  static const jl::limits::JointLimit joint = jl::limits::JointLimit::quaternion_field("shoulder", f.field);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(joint.evaluate(f.queries[i++ & 4095]));
  }
  annotate(state, f);
}

void BM_FieldLearn(benchmark::State& state) {
  const auto pts = shoulder_points(static_cast<std::size_t>(state.range(0)), 3);
  std::size_t prims = 0;
  for (auto _ : state) {
    const auto field = jl::field::Field3::learn(pts);
    prims = field.voxels().size();
    benchmark::DoNotOptimize(prims);
  }
  state.counters["primitives"] = static_cast<double>(prims);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

// Hierarchical limits: the shoulder, then the elbow conditioned on it through the keyframe
// voxels and their smooth transition, learned from 200,000 frames of the synthetic subject.
struct ArmFixture {
  jl::limits::JointLimitModel model;
  std::vector<jl::limits::JointPose> shoulders, elbows;
  // A tracker's queries: consecutive poses along a path through the valid set (64 steps
  // between successive random valid poses, shoulder by slerp, elbow linearly).
  std::vector<jl::limits::JointPose> path_shoulders, path_elbows;
  jl::io::PoseTable table;
  ArmFixture() {
    const jl::synthetic::SyntheticArm arm;
    jl::limits::LearnOptions o;
    o.couplings = {{"shoulder", "elbow"}};
    model = jl::limits::learn_model({arm.sweep(200000, 1)}, o);
    std::mt19937_64 rng(2);
    for (int i = 0; i < 4096; ++i) {
      if (i % 2) {
        const auto p = arm.sample_valid(rng);
        shoulders.push_back(jl::limits::JointPose::of_rotation(p.shoulder));
        elbows.push_back(jl::limits::JointPose::of_angles(p.elbow[0], p.elbow[1]));
      } else {
        shoulders.push_back(jl::limits::JointPose::of_rotation(jl::random::uniform_rotation(rng)));
        elbows.push_back(jl::limits::JointPose::of_angles(jl::random::uniform(rng, -1.0, 3.2), jl::random::uniform(rng, -2.2, 2.1)));
      }
    }
    auto a = arm.sample_valid(rng);
    while (path_shoulders.size() < 4096) {
      const auto b = arm.sample_valid(rng);
      for (int k = 0; k < 64; ++k) {
        const double t = k / 64.0;
        const Eigen::Vector2d e = (1.0 - t) * a.elbow + t * b.elbow;
        path_shoulders.push_back(jl::limits::JointPose::of_rotation(a.shoulder.slerp(t, b.shoulder)));
        path_elbows.push_back(jl::limits::JointPose::of_angles(e[0], e[1]));
      }
      a = b;
    }
    table = arm.sweep(1000000, 7);
  }
};

const ArmFixture& arm_fixture() {
  static const ArmFixture f;
  return f;
}

void annotate_arm(benchmark::State& state, const ArmFixture& f) {
  const auto& c = *f.model.coupling_of("elbow");
  state.counters["keyframes"] = static_cast<double>(c.keyframes().size());
  state.counters["lattice_nodes"] = static_cast<double>(c.lattice().nodes());
  state.SetItemsProcessed(state.iterations());
}

// One pose, both joints, everything a hierarchical check needs: the shoulder's value and tangent
// gradient; the elbow conditioned on the shoulder, with its gradients in the elbow angles and in
// the shoulder's tangent space; the elbow's own limit (both must hold, limits/model.hpp).
void hierarchical_check(benchmark::State& state, const std::vector<jl::limits::JointPose>& shoulders,
                        const std::vector<jl::limits::JointPose>& elbows, std::size_t mask = 4095) {
  const ArmFixture& f = arm_fixture();
  const jl::limits::JointLimit& shoulder = f.model.at("shoulder");
  const jl::limits::Coupling& elbow = *f.model.coupling_of("elbow");
  const jl::limits::JointLimit& own = f.model.at("elbow");
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & mask;
    benchmark::DoNotOptimize(elbow.evaluate(shoulders[k], elbows[k], &own, &shoulder));
  }
  annotate_arm(state, f);
}

void BM_HierarchicalCheck(benchmark::State& state) {
  hierarchical_check(state, arm_fixture().shoulders, arm_fixture().elbows);
}

// The same on the first 256 of those poses only, cycled: what the check costs when the data it
// reads stays in the core's own caches (about 1 MB of L2 here). The difference from
// BM_HierarchicalCheck is the cost of reaching the rest of the memory hierarchy.
void BM_HierarchicalCheckCacheResident(benchmark::State& state) {
  hierarchical_check(state, arm_fixture().shoulders, arm_fixture().elbows, 255);
}

// The same as two calls (the shoulder, then the elbow with its own limit): what the lookups'
// interleaving in one call saves.
void BM_HierarchicalCheckTwoCalls(benchmark::State& state) {
  const ArmFixture& f = arm_fixture();
  const jl::limits::JointLimit& shoulder = f.model.at("shoulder");
  const jl::limits::Coupling& elbow = *f.model.coupling_of("elbow");
  const jl::limits::JointLimit& own = f.model.at("elbow");
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & 4095;
    benchmark::DoNotOptimize(shoulder.evaluate(f.shoulders[k]));
    benchmark::DoNotOptimize(elbow.evaluate(f.shoulders[k], f.elbows[k], &own));
  }
  annotate_arm(state, f);
}

// The same along a path (coherent queries, as a tracker makes them).
void BM_HierarchicalCheckPath(benchmark::State& state) {
  hierarchical_check(state, arm_fixture().path_shoulders, arm_fixture().path_elbows);
}

// The same without gradients (validity only).
void BM_HierarchicalValue(benchmark::State& state) {
  const ArmFixture& f = arm_fixture();
  const jl::limits::JointLimit& shoulder = f.model.at("shoulder");
  const jl::limits::Coupling& elbow = *f.model.coupling_of("elbow");
  const jl::limits::JointLimit& own = f.model.at("elbow");
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & 4095;
    benchmark::DoNotOptimize(shoulder.value(f.shoulders[k]) >= shoulder.iso());
    double own_value = 0.0;
    benchmark::DoNotOptimize(std::min(elbow.value(f.shoulders[k], f.elbows[k], &own, &own_value), own_value));
  }
  annotate_arm(state, f);
}

// The same check on a model from a file, e.g. one learned from real recordings:
//   JOINTLIMITS_BENCH_MODEL=uiprmd.json jointlimits_bench --benchmark_filter=HierarchicalCheckModelFile
// (a shoulder and an elbow coupled to it). Its 4,096 poses: half uniform random (shoulder Haar,
// elbow angles uniform in [−π, π]), half valid, found by projecting uniform random poses onto the
// valid set (so near its boundary, where a solver's queries are).
void BM_HierarchicalCheckModelFile(benchmark::State& state) {
  const char* path = std::getenv("JOINTLIMITS_BENCH_MODEL");
  if (path == nullptr) {
    state.SkipWithError("set JOINTLIMITS_BENCH_MODEL to a model file with a shoulder and an elbow coupled to it");
    return;
  }
  struct Queries {
    jl::limits::JointLimitModel model;
    std::vector<jl::limits::JointPose> shoulders, elbows;
    std::string error;  // why the benchmark cannot run, or empty
  };
  static const Queries q = [&] {
    Queries out;
    try {
      out.model = jl::limits::load_model(path);
    } catch (const std::exception& e) {
      out.error = e.what();
      return out;
    }
    if (out.model.find("shoulder") == nullptr || out.model.coupling_of("elbow") == nullptr) {
      out.error = std::string(path) + ": no shoulder with an elbow coupled to it";
      return out;
    }
    const jl::solver::Projector projector(out.model, {"shoulder", "elbow"});
    std::mt19937_64 rng(2);
    for (int attempts = 0; out.shoulders.size() < 4096; ++attempts) {
      if (attempts > 100000) {
        out.error = std::string(path) + ": fewer than 2,048 of 100,000 projections made a pose valid";
        return out;
      }
      std::vector<jl::limits::JointPose> p{jl::limits::JointPose::of_rotation(jl::random::uniform_rotation(rng)),
                                           jl::limits::JointPose::of_angles(jl::random::uniform(rng, -std::numbers::pi, std::numbers::pi),
                                                                            jl::random::uniform(rng, -std::numbers::pi, std::numbers::pi))};
      if (out.shoulders.size() % 2 == 1) {
        const jl::solver::FrameProjection r = projector.project(p);
        if (!r.made_valid) continue;
        p = r.poses;
      }
      out.shoulders.push_back(p[0]);
      out.elbows.push_back(p[1]);
    }
    return out;
  }();
  if (!q.error.empty()) {
    state.SkipWithError(q.error.c_str());
    return;
  }
  const jl::limits::Coupling* elbow = q.model.coupling_of("elbow");
  const jl::limits::JointLimit& shoulder = q.model.at("shoulder");
  const jl::limits::JointLimit& own = q.model.at("elbow");
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & 4095;
    benchmark::DoNotOptimize(elbow->evaluate(q.shoulders[k], q.elbows[k], &own, &shoulder));
  }
  state.counters["keyframes"] = static_cast<double>(elbow->keyframes().size());
  state.SetItemsProcessed(state.iterations());
}

// The machine's latency for one dependent load from a buffer of the given size (MB), random
// cache lines in one cycle (a pointer chase): the yardstick for the lookups above, whose cost
// beyond BM_HierarchicalCheckCacheResident is such loads.
void BM_DependentLoadLatency(benchmark::State& state) {
  const std::size_t lines = static_cast<std::size_t>(state.range(0)) * 1024 * 1024 / 64;
  std::vector<std::size_t> order(lines);
  for (std::size_t i = 0; i < lines; ++i) order[i] = i;
  std::mt19937_64 rng(5);
  std::shuffle(order.begin() + 1, order.end(), rng);
  std::vector<std::size_t> next(lines * 8);  // one index per 64-byte line
  for (std::size_t i = 0; i < lines; ++i) next[order[i] * 8] = order[(i + 1) % lines] * 8;
  std::size_t p = 0;
  for (auto _ : state) {
    p = next[p];
    benchmark::DoNotOptimize(p);
  }
  state.SetItemsProcessed(state.iterations());
}

// A batch check of a 10^6-frame pose table on every hardware thread (wall-clock time).
void BM_CheckTableBatch(benchmark::State& state) {
  const ArmFixture& f = arm_fixture();
  for (auto _ : state) {
    const auto check = jl::limits::check_table(f.model, f.table);
    benchmark::DoNotOptimize(check.value.data());
  }
  state.counters["threads"] = static_cast<double>(jl::parallel::threads());
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.table.frames()));
}

}  // namespace

BENCHMARK(BM_FieldValueIndexed);
BENCHMARK(BM_FieldValueNaive);
BENCHMARK(BM_FieldValueGradientIndexed);
BENCHMARK(BM_FieldValueGradientNaive);
BENCHMARK(BM_JointEvaluateQuaternion);
BENCHMARK(BM_HierarchicalCheck);
BENCHMARK(BM_HierarchicalCheckCacheResident);
BENCHMARK(BM_HierarchicalCheckTwoCalls);
BENCHMARK(BM_HierarchicalCheckPath);
BENCHMARK(BM_HierarchicalValue);
BENCHMARK(BM_HierarchicalCheckModelFile);
BENCHMARK(BM_DependentLoadLatency)->ArgName("MB")->Arg(1)->Arg(4)->Arg(32);
BENCHMARK(BM_CheckTableBatch)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_FieldLearn)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond)->Iterations(3);

BENCHMARK_MAIN();

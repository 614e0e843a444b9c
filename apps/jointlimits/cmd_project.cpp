// jointlimits project --model MODEL.json INPUT -o OUT.csv [--moved MOVED.csv] [--json]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include "common.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/solver/projection.hpp"

namespace jointlimits::cli {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// OUT.csv → OUT.moved.csv (or OUT + ".moved.csv" without a .csv suffix).
std::string moved_path(const std::string& out) {
  const std::string ext = ".csv";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0) {
    return out.substr(0, out.size() - ext.size()) + ".moved.csv";
  }
  return out + ".moved.csv";
}

}  // namespace

void register_project(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::string model;
    std::string input;
    std::string output;
    std::string moved;
    bool json = false;
    bool simple = false;
    bool no_refine = false;
    int seeds = solver::ProjectionParams{}.seed_candidates;
    int iterations = solver::ProjectionParams{}.solver.max_iterations;
    double min_progress = solver::ProjectionParams{}.min_progress;
    int halvings = solver::ProjectionParams{}.max_halvings;
    unsigned threads = 0;
    InputFlags input_flags;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("project", "replace every invalid pose by a valid one close to it (docs/solver.md)");
  cmd->add_option("-m,--model", st->model, "model file (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("input", st->input, "pose table (.csv) or motion capture (.c3d, .trc, .bvh, .amc)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", st->output, "projected pose table (CSV): the input's columns and frame numbers")->required();
  cmd->add_option("--moved", st->moved,
                  "per-frame report: frame,was_valid,valid,outcome,iterations,<J>.moved_deg (default: OUT.moved.csv; '-' for stdout)");
  cmd->add_flag("--json", st->json, "print the summary as one JSON object on stdout");
  cmd->add_flag("--simple-step", st->simple, "use the paper's two-level step J_C^+ C + (I - J_C^+ J_C) dθ0 instead of the recursive priority step");
  cmd->add_flag("--no-refine", st->no_refine, "return the seeds (nearest valid point towards the nearest primitive centres) without the solver");
  cmd->add_option("--seeds", st->seeds, "primitive centres tried per invalid joint")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--max-iterations", st->iterations, "solver iterations per frame (the library's default, as in the benchmarks)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--min-progress", st->min_progress, "stop refining a frame when an iteration gains less than this (radians)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--max-halvings", st->halvings, "line-search halvings of a step before the refinement of a frame ends")
      ->check(CLI::Range(0, 30))
      ->capture_default_str();
  cmd->add_option("--threads", st->threads, "at most this many threads project frames (0: every hardware thread; one per 64 frames)")
      ->check(CLI::Range(0U, 1024U))
      ->capture_default_str();
  st->input_flags.add_to(*cmd);
  cmd->callback([st, &g]() {
    if (st->output == "-" && st->moved.empty()) {
      throw InvalidInputError("project: with -o - (stdout) give the per-frame report a path with --moved PATH");
    }
    const limits::JointLimitModel model = limits::load_model(st->model);
    const std::vector<capture::Input> inputs = load_inputs({st->input}, st->input_flags, g);
    if (inputs.front().tables.size() != 1) {
      throw InvalidInputError(st->input + ": gives " + std::to_string(inputs.front().tables.size()) +
                              " pose tables (one per arm); choose one arm with --side left or --side right");
    }
    const io::PoseTable& table = inputs.front().tables.front();
    solver::ProjectionParams params;
    params.seed_candidates = st->seeds;
    params.solver.max_iterations = st->iterations;
    params.min_progress = st->min_progress;
    params.max_halvings = st->halvings;
    params.refine = !st->no_refine;
    params.rule = st->simple ? solver::StepRule::kSimple : solver::StepRule::kPriority;
    const auto t0 = std::chrono::steady_clock::now();
    solver::TableProjection p = solver::project_table(model, table, params, st->threads);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (const std::string& j : p.ignored) {
      if (!g.quiet) std::cerr << "jointlimits: warning: " << st->input << ": joint '" << j << "' is not in the model; copied unchanged\n";
    }

    // Per-frame report and summary.
    std::ostringstream moved;
    moved << "frame,was_valid,valid,seeded,refined,outcome,iterations";
    for (const auto& j : p.joints) moved << "," << j << ".moved_deg";
    moved << "\n";
    std::int64_t evaluated = 0, invalid = 0, made_valid = 0, iterations = 0, converged = 0, pulled_back = 0;
    std::vector<double> sum(p.joints.size(), 0.0), largest(p.joints.size(), 0.0);
    std::vector<std::int64_t> count(p.joints.size(), 0);
    for (std::size_t f = 0; f < p.frames.size(); ++f) {
      const solver::FrameProjection& fp = p.frames[f];
      const bool known = !fp.moved.empty();
      moved << table.frame[f] << ",";
      if (known) {
        ++evaluated;
        moved << (fp.was_valid ? 1 : 0) << "," << (fp.made_valid ? 1 : 0) << "," << (fp.seeded ? 1 : 0) << "," << (fp.refined ? 1 : 0)
              << "," << (fp.was_valid ? "unchanged" : solver::to_string(fp.outcome)) << "," << fp.iterations;
        if (!fp.was_valid) {
          ++invalid;
          made_valid += fp.made_valid ? 1 : 0;
          iterations += fp.iterations;
          converged += fp.outcome == solver::Outcome::kConverged ? 1 : 0;
          pulled_back += fp.pulled_back ? 1 : 0;
        }
      } else {
        moved << ",,,,,";
      }
      for (std::size_t k = 0; k < p.joints.size(); ++k) {
        const double m = p.moved(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(f));
        moved << ",";
        if (std::isnan(m)) continue;
        moved << number(m * kDeg);
        if (!fp.was_valid) {
          sum[k] += m;
          largest[k] = std::max(largest[k], m);
          ++count[k];
        }
      }
      moved << "\n";
    }
    // Both outputs are assembled before either is written.
    std::ostringstream table_text;
    io::write_pose_table(table_text, p.table);
    const std::string moved_file = st->moved.empty() ? moved_path(st->output) : st->moved;
    write_output(st->output, table_text.str());
    write_output(moved_file, moved.str());

    const double per = invalid > 0 ? seconds / static_cast<double>(invalid) : 0.0;
    if (st->json) {
      nlohmann::json joints = nlohmann::json::object();
      for (std::size_t k = 0; k < p.joints.size(); ++k) {
        joints[p.joints[k]] = {{"frames_projected", count[k]},
                               {"mean_moved_deg", count[k] > 0 ? sum[k] / static_cast<double>(count[k]) * kDeg : 0.0},
                               {"max_moved_deg", largest[k] * kDeg}};
      }
      const nlohmann::json doc = {{"frames", static_cast<std::int64_t>(table.frames())},
                                  {"evaluated", evaluated},
                                  {"invalid", invalid},
                                  {"made_valid", made_valid},
                                  {"made_valid_fraction", invalid > 0 ? static_cast<double>(made_valid) / static_cast<double>(invalid) : 1.0},
                                  {"solver_converged", converged},
                                  {"pulled_back", pulled_back},
                                  {"mean_iterations", invalid > 0 ? static_cast<double>(iterations) / static_cast<double>(invalid) : 0.0},
                                  {"seconds", seconds},
                                  {"seconds_per_invalid_frame", per},
                                  {"threads", p.threads},
                                  {"step", st->simple ? "simple" : "priority"},
                                  {"joints", joints},
                                  {"output", st->output},
                                  {"moved", moved_file}};
      std::cout << doc.dump(2) << "\n";
    } else if (!g.quiet && st->output != "-" && moved_file != "-") {
      std::printf("%lld frame(s), %lld evaluated, %lld invalid, %lld made valid (%.2f %%); solver converged on %lld, %.2f iterations per invalid frame\n",
                  static_cast<long long>(table.frames()), static_cast<long long>(evaluated), static_cast<long long>(invalid),
                  static_cast<long long>(made_valid), invalid > 0 ? 100.0 * static_cast<double>(made_valid) / static_cast<double>(invalid) : 100.0,
                  static_cast<long long>(converged), invalid > 0 ? static_cast<double>(iterations) / static_cast<double>(invalid) : 0.0);
      for (std::size_t k = 0; k < p.joints.size(); ++k) {
        std::printf("  %s: over %lld invalid frame(s) moved by %.2f° on average, %.2f° at most\n", p.joints[k].c_str(), static_cast<long long>(count[k]),
                    count[k] > 0 ? sum[k] / static_cast<double>(count[k]) * kDeg : 0.0, largest[k] * kDeg);
      }
      std::printf("%.3f s (%.2f µs per invalid frame, %u thread(s)); wrote %s and %s\n", seconds, per * 1e6, p.threads,
                  st->output.c_str(), moved_file.c_str());
    }
  });
}

}  // namespace jointlimits::cli

// jointlimits check --model MODEL.json INPUT... [--json] [--per-frame OUT.csv]
#include <iostream>
#include <memory>
#include <sstream>

#include "common.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/limits/model_io.hpp"

namespace jointlimits::cli {
namespace {

double fraction(std::int64_t k, std::int64_t n) { return n > 0 ? static_cast<double>(k) / static_cast<double>(n) : 0.0; }

}  // namespace

void register_check(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::string model;
    std::vector<std::string> inputs;
    bool json = false;
    std::string per_frame;
    InputFlags input;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("check", "check the frames of pose tables against a model");
  cmd->add_option("-m,--model", st->model, "model file (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("inputs", st->inputs, "pose tables (.csv) or motion capture (.c3d, .trc, .bvh, .amc)")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--json", st->json, "print the summary as one JSON object on stdout");
  cmd->add_option("--per-frame", st->per_frame,
                  "write frame,valid,failed,<J>.F,<J>.valid per frame to this CSV ('-' for stdout)");
  st->input.add_to(*cmd);
  cmd->callback([st, &g]() {
    const limits::JointLimitModel model = limits::load_model(st->model);
    // Read and check everything before writing anything.
    const std::vector<capture::Input> inputs = load_inputs(st->inputs, st->input, g);
    std::vector<io::PoseTable> tables;
    std::vector<std::string> labels;  // per table: "" for pose tables, the arm side for motion capture
    std::vector<std::size_t> origin;  // per table: input index
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      for (std::size_t k = 0; k < inputs[i].tables.size(); ++k) {
        tables.push_back(inputs[i].tables[k]);
        labels.push_back(inputs[i].arms.empty() ? "" : capture::side_name(inputs[i].arms[k].side));
        origin.push_back(i);
      }
    }
    std::vector<limits::TableCheck> checks;
    limits::CheckSummary summary;
    for (std::size_t t = 0; t < tables.size(); ++t) {
      checks.push_back(limits::check_table(model, tables[t]));
      limits::accumulate(summary, checks.back());
      for (const std::string& j : checks.back().ignored) {
        if (!g.quiet) std::cerr << "jointlimits: warning: " << st->inputs[origin[t]] << ": joint '" << j << "' is not in the model; ignored\n";
      }
    }
    if (!st->per_frame.empty()) {
      // Columns: [input,]frame,valid then <J>.F,<J>.valid for every joint checked in any input.
      std::vector<std::string> joints;
      for (const auto& c : checks) {
        for (const auto& j : c.joints) if (std::find(joints.begin(), joints.end(), j) == joints.end()) joints.push_back(j);
      }
      const bool multi = st->inputs.size() > 1;
      const bool sided = std::any_of(labels.begin(), labels.end(), [](const std::string& l) { return !l.empty(); });
      std::ostringstream out;
      if (multi) out << "input,";
      if (sided) out << "side,";
      out << "frame,valid,failed";
      for (const auto& j : joints) out << "," << j << ".F," << j << ".valid";
      out << "\n";
      for (std::size_t t = 0; t < tables.size(); ++t) {
        const auto& c = checks[t];
        std::vector<int> col(joints.size(), -1);
        for (std::size_t k = 0; k < joints.size(); ++k) {
          for (std::size_t m = 0; m < c.joints.size(); ++m) if (c.joints[m] == joints[k]) col[k] = static_cast<int>(m);
        }
        for (std::size_t f = 0; f < c.frames(); ++f) {
          if (multi) out << origin[t] << ",";
          if (sided) out << labels[t] << ",";
          out << tables[t].frame[f] << ",";
          if (c.evaluated(f)) out << (c.frame_valid(f) ? 1 : 0);
          // The joints that failed, '|'-separated (a coupled joint fails on its own limit or on
          // its limit conditioned on its parent).
          out << ",";
          bool first = true;
          for (std::size_t m = 0; m < c.joints.size(); ++m) {
            if (c.known(m, f) && !c.valid(m, f)) {
              out << (first ? "" : "|") << c.joints[m];
              first = false;
            }
          }
          for (std::size_t k = 0; k < joints.size(); ++k) {
            const int m = col[k];
            if (m < 0 || !c.known(static_cast<std::size_t>(m), f)) {
              out << ",,";
            } else {
              out << "," << number(c.value(m, static_cast<Eigen::Index>(f))) << "," << (c.valid(static_cast<std::size_t>(m), f) ? 1 : 0);
            }
          }
          out << "\n";
        }
      }
      write_output(st->per_frame, out.str());
    }
    if (st->json) {
      nlohmann::json joints = nlohmann::json::object();
      for (const auto& j : summary.joints) {
        nlohmann::json o = {{"evaluated", j.evaluated}, {"valid", j.valid}, {"valid_fraction", fraction(j.valid, j.evaluated)},
                            {"missing", j.missing}};
        o["min_margin"] = j.evaluated > 0 ? nlohmann::json(j.min_margin) : nlohmann::json(nullptr);
        const limits::Coupling* c = model.coupling_of(j.joint);
        o["conditioned_on"] = c != nullptr ? nlohmann::json(c->parent()) : nlohmann::json(nullptr);
        joints[j.joint] = o;
      }
      const nlohmann::json doc = {{"frames", summary.frames},
                                  {"evaluated", summary.evaluated},
                                  {"valid", summary.valid},
                                  {"valid_fraction", fraction(summary.valid, summary.evaluated)},
                                  {"skipped", summary.frames - summary.evaluated},
                                  {"joints", joints},
                                  {"model", st->model},
                                  {"inputs", inputs_json(inputs)}};
      std::cout << doc.dump(2) << "\n";
    } else if (!g.quiet && st->per_frame != "-") {
      std::cout << inputs_text(inputs);
      std::printf("%lld frame(s), %lld evaluated, %lld valid (%.2f %%)\n", static_cast<long long>(summary.frames),
                  static_cast<long long>(summary.evaluated), static_cast<long long>(summary.valid),
                  100.0 * fraction(summary.valid, summary.evaluated));
      for (const auto& j : summary.joints) {
        std::printf("  %s: %lld evaluated, %lld valid (%.2f %%), %lld unknown\n", j.joint.c_str(),
                    static_cast<long long>(j.evaluated), static_cast<long long>(j.valid),
                    100.0 * fraction(j.valid, j.evaluated), static_cast<long long>(j.missing));
      }
    }
  });
}

}  // namespace jointlimits::cli

// jointlimits learn INPUT... -o MODEL.json
#include <iostream>
#include <memory>

#include "common.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/model_io.hpp"

namespace jointlimits::cli {

void register_learn(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::vector<std::string> inputs;
    std::string output;
    bool json = false;
    LearnFlags flags;
    InputFlags input;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("learn", "learn a joint-limit model from pose tables (CSV)");
  cmd->add_option("inputs", st->inputs, "pose tables (.csv, docs/pose-table.md) or motion capture (.c3d, .trc, .bvh, .amc)")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", st->output, "model file to write (JSON)")->required();
  cmd->add_flag("--json", st->json, "print the learning summary as JSON on stdout");
  st->flags.add_to(*cmd);
  st->input.add_to(*cmd);
  cmd->callback([st, &g]() {
    limits::LearnOptions options = st->flags.resolve();
    const std::vector<capture::Input> inputs = load_inputs(st->inputs, st->input, g);
    std::vector<io::PoseTable> tables;
    std::vector<std::string> paths;
    for (const auto& in : inputs) {
      tables.insert(tables.end(), in.tables.begin(), in.tables.end());
      paths.insert(paths.end(), in.tables.size(), in.path);
    }
    st->flags.apply_couplings(options, tables);
    const std::optional<limits::MarginChoice> margin = st->flags.apply_margin(options, tables, paths);
    limits::LearnReport report;
    const limits::JointLimitModel model = limits::learn_model(tables, options, &report);
    limits::save_model(st->output, model);
    if (st->json) {
      nlohmann::json j = learn_report_json(report, model);
      j["model"] = st->output;
      j["inputs"] = inputs_json(inputs);
      j["margin_deg"] = options.margin * 180.0 / 3.14159265358979323846;
      j["margin_outward"] = options.margin_outward;
      if (margin) j["margin_selection"] = margin_json(*margin);
      std::cout << j.dump(2) << "\n";
    } else if (!g.quiet) {
      std::cout << inputs_text(inputs) << (margin ? margin_text(*margin) : "");
      if (options.margin > 0.0) std::cout << margin_setting_text(options) << "\n";
      std::cout << learn_report_text(report, model) << "model written to " << st->output << "\n";
    }
  });
}

}  // namespace jointlimits::cli

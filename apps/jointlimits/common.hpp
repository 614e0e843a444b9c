#pragma once
// Shared pieces of the jointlimits command-line tool: option groups and output helpers.
// The commands hold no algorithm; they parse, call the library and print.

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "jointlimits/capture/inputs.hpp"
#include "jointlimits/limits/evaluate.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/synthetic/evaluation.hpp"

namespace jointlimits::cli {

struct GlobalOptions {
  bool quiet = false;
};

/// Field and voxel options shared by `learn` and `demo`.
struct LearnFlags {
  limits::LearnOptions options;
  std::vector<std::string> sequences;  // "JOINT=SEQ"
  std::string reference = "com";
  double interval_margin_deg = 0.0;
  std::vector<std::string> couple;  // "PARENT:CHILD"
  bool no_couple = false;
  std::string margin = "0";  // degrees or "auto"
  double target_acceptance = 0.95;
  std::string group_by;
  std::vector<double> margin_candidates_deg{0, 2.5, 5, 7.5, 10, 15, 20};
  std::string margin_outward = "1";  // a fraction in [0, 1] or "auto"
  std::vector<double> outward_candidates{0, 0.25, 0.5, 1};
  void add_to(CLI::App& app);
  /// Turns the parsed flags into library options. @throws InvalidInputError.
  limits::LearnOptions resolve() const;
  /// Couplings: the --couple pairs, else shoulder:elbow when the tables have both joints
  /// (the arm pipeline), none with --no-couple.
  void apply_couplings(limits::LearnOptions& o, const std::vector<io::PoseTable>& tables) const;
  /// With --margin auto, chooses the margin by leave-one-group-out cross-validation over the
  /// tables (group of table i: the first match of --group-by in paths[i], or the path itself)
  /// and stores it in o; returns the choice (nullopt for a fixed margin).
  std::optional<limits::MarginChoice> apply_margin(limits::LearnOptions& o, const std::vector<io::PoseTable>& tables,
                                                   const std::vector<std::string>& paths) const;
};

nlohmann::json margin_json(const limits::MarginChoice& c);
/// "generalisation margin M°", with ", outward fraction F" when the margin is drawn back.
std::string margin_setting_text(const limits::LearnOptions& o);
std::string margin_text(const limits::MarginChoice& c);

/// Options for reading motion-capture inputs, shared by learn, check and extract.
struct InputFlags {
  std::string side = "right";
  std::string marker_map;
  std::string asf;
  double bvh_unit = 0.01;
  double straight_arm_deg = 20.0;
  std::string joints;  // "leg" or "COLUMN=JOINT,..."
  void add_to(CLI::App& app);
  /// @throws InvalidInputError, IoError, DataError (marker map).
  capture::InputOptions resolve() const;
};

/// Reads every input (pose tables pass through; motion capture becomes arm tables).
std::vector<capture::Input> load_inputs(const std::vector<std::string>& paths, const InputFlags& flags, const GlobalOptions& g);

/// Per-input JSON and text reports of the motion-capture extraction.
nlohmann::json inputs_json(const std::vector<capture::Input>& inputs);
std::string inputs_text(const std::vector<capture::Input>& inputs);

/// True when progress may be printed (stderr is a terminal and not --quiet).
bool show_progress(const GlobalOptions& g);

/// The shortest decimal form that reads back to the same double (std::to_chars), for CSV cells.
std::string number(double v);

/// Writes `text` to `path` atomically, or to stdout when path is "-".
void write_output(const std::string& path, const std::string& text);

nlohmann::json learn_report_json(const limits::LearnReport& report, const limits::JointLimitModel& model);
std::string learn_report_text(const limits::LearnReport& report, const limits::JointLimitModel& model);

nlohmann::json accuracy_json(const synthetic::AccuracyReport& r);
std::string accuracy_text(const synthetic::AccuracyReport& r);

/// Probe and baseline options shared by `evaluate` and `demo`.
struct EvaluationFlags {
  limits::EvaluationOptions eval;
  bool match = true;
  std::string box_sequence = "zxy";
  void add_to(CLI::App& app);
};

struct EvaluationOutput {
  nlohmann::json json;
  std::string text;
};

/// The learned model, its uncoupled version and the baselines fitted to `train`, scored on
/// `test` and on probes made from `train` (and against `truth` when given).
EvaluationOutput evaluate_against_baselines(const std::vector<io::PoseTable>& train, const std::vector<io::PoseTable>& test,
                                            const limits::JointLimitModel& model, const EvaluationFlags& flags,
                                            const limits::FrameLimits* truth);

void register_learn(CLI::App& app, GlobalOptions& g);
void register_check(CLI::App& app, GlobalOptions& g);
void register_inspect(CLI::App& app, GlobalOptions& g);
void register_synth(CLI::App& app, GlobalOptions& g);
void register_demo(CLI::App& app, GlobalOptions& g);
void register_extract(CLI::App& app, GlobalOptions& g);
void register_info(CLI::App& app, GlobalOptions& g);
void register_compare(CLI::App& app, GlobalOptions& g);
void register_evaluate(CLI::App& app, GlobalOptions& g);
void register_project(CLI::App& app, GlobalOptions& g);
void register_stereo_sequence(CLI::App& app, GlobalOptions& g);
void register_track(CLI::App& app, GlobalOptions& g);

}  // namespace jointlimits::cli

// jointlimits evaluate (--train FILES --test FILES | --synthetic) [--json]
// The learned hierarchical model against baselines fitted to the same training frames.
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "common.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/limits/baselines.hpp"
#include "jointlimits/limits/evaluate.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/synthetic/evaluation.hpp"

namespace jointlimits::cli {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string fixed(double v, int digits = 4) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// The smallest baseline margin in [−45°, 45°] (bisection; acceptance grows with the margin) at
// which the baseline accepts at least `target` of the test frames: a negative margin tightens
// a baseline that accepts more than the learned model, a positive one widens it.
template <class Baseline>
double matching_margin(const std::vector<io::PoseTable>& train, const limits::FrameSet& test, double target,
                       limits::BaselineOptions bo) {
  auto accepted = [&](double m) {
    bo.margin = m;
    const Baseline b = Baseline::fit(train, bo);
    std::size_t n = 0;
    for (const auto& f : test.frames) n += b.valid(test.joints, f) ? 1 : 0;
    return test.frames.empty() ? 1.0 : static_cast<double>(n) / static_cast<double>(test.frames.size());
  };
  double lo = -45.0 * kDeg, hi = 45.0 * kDeg;
  if (accepted(lo) >= target) return lo;
  if (accepted(hi) < target) return hi;
  for (int i = 0; i < 16; ++i) {
    const double mid = 0.5 * (lo + hi);
    (accepted(mid) >= target ? hi : lo) = mid;
  }
  return hi;
}

std::string signed_deg(double rad) { return (rad > 0 ? "+" : "") + fixed(rad / kDeg, 2); }

// A baseline under another name (for the acceptance-matched variants).
class Renamed final : public limits::FrameLimits {
 public:
  Renamed(std::string name, std::unique_ptr<limits::FrameLimits> inner) : name_(std::move(name)), inner_(std::move(inner)) {}
  [[nodiscard]] std::string name() const override { return name_; }
  [[nodiscard]] bool valid(std::span<const std::string> n, std::span<const std::optional<limits::JointPose>> p) const override {
    return inner_->valid(n, p);
  }

 private:
  std::string name_;
  std::unique_ptr<limits::FrameLimits> inner_;
};

}  // namespace

EvaluationOutput evaluate_against_baselines(const std::vector<io::PoseTable>& train, const std::vector<io::PoseTable>& test,
                                            const limits::JointLimitModel& model, const EvaluationFlags& flags,
                                            const limits::FrameLimits* truth) {
  EvaluationOutput result;
  limits::BaselineOptions bo;
  bo.box_sequence = rotation::EulerSequence::parse(flags.box_sequence);
  const auto box = limits::EulerBoxLimits::fit(train, bo);
  const auto cone = limits::SwingTwistLimits::fit(train, bo);
  const std::vector<std::string> joints = limits::FrameSet::joints_of(train);
  const limits::FrameSet train_set = limits::FrameSet::from_tables(train, joints);
  const limits::FrameSet test_set = limits::FrameSet::from_tables(test, joints);
  if (test_set.frames.empty()) throw InvalidInputError("evaluate: no test frame has every joint known");

  std::vector<std::unique_ptr<limits::FrameLimits>> owned;
  owned.push_back(std::make_unique<limits::ModelLimits>(model.couplings().empty() ? "implicit" : "hierarchical", model));
  if (!model.couplings().empty()) owned.push_back(std::make_unique<limits::ModelLimits>("implicit, uncoupled", model.without_couplings()));
  owned.push_back(std::make_unique<limits::EulerBoxLimits>(box));
  owned.push_back(std::make_unique<limits::SwingTwistLimits>(cone));
  nlohmann::json matched = nlohmann::json::object();
  if (flags.match) {
    // Baselines widened or tightened until they accept as many held-out frames as the learned
    // model (the smallest margin at which they accept at least as many).
    std::size_t n = 0;
    for (const auto& f : test_set.frames) n += owned.front()->valid(test_set.joints, f) ? 1 : 0;
    const double target = static_cast<double>(n) / static_cast<double>(test_set.frames.size());
    limits::BaselineOptions wide = bo;
    wide.margin = matching_margin<limits::EulerBoxLimits>(train, test_set, target, bo);
    if (wide.margin != 0.0) {
      owned.push_back(std::make_unique<Renamed>("euler-box " + signed_deg(wide.margin) + "°",
                                                std::make_unique<limits::EulerBoxLimits>(limits::EulerBoxLimits::fit(train, wide))));
      matched["euler-box"] = wide.margin / kDeg;
    }
    wide.margin = matching_margin<limits::SwingTwistLimits>(train, test_set, target, bo);
    if (wide.margin != 0.0) {
      owned.push_back(std::make_unique<Renamed>("swing-twist-cone " + signed_deg(wide.margin) + "°",
                                                std::make_unique<limits::SwingTwistLimits>(limits::SwingTwistLimits::fit(train, wide))));
      matched["swing-twist-cone"] = wide.margin / kDeg;
    }
  }
  std::vector<const limits::FrameLimits*> all;
  for (const auto& o : owned) all.push_back(o.get());
  const std::vector<limits::ProbeSet> probes = limits::make_probes(train_set, box, flags.eval);
  const std::vector<limits::LimitsScore> scores = limits::score_limits(all, test_set, probes, truth);

  {
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& s : scores) {
      nlohmann::json pr = nlohmann::json::object();
      for (const auto& p : s.probes) {
        nlohmann::json o = {{"count", p.count}, {"rejected", p.rejected}};
        if (p.truly_invalid) {
          o["truly_invalid"] = *p.truly_invalid;
          o["truly_invalid_rejected"] = p.truly_invalid_rejected ? nlohmann::json(*p.truly_invalid_rejected) : nlohmann::json(nullptr);
        }
        pr[p.probe] = o;
      }
      nlohmann::json row = {{"name", s.name}, {"held_out", s.held_out}, {"held_out_accepted", s.held_out_accepted}, {"probes", pr}};
      if (s.truth) {
        row["ground_truth"] = {{"uniform_valid", s.truth->valid}, {"uniform_invalid", s.truth->invalid},
                               {"true_positive_rate", s.truth->true_positive_rate},
                               {"true_negative_rate", s.truth->true_negative_rate},
                               {"balanced_accuracy", s.truth->balanced_accuracy}, {"iou", s.truth->iou}};
      }
      rows.push_back(std::move(row));
    }
    result.json = {{"train_frames", train_set.frames.size()}, {"test_frames", test_set.frames.size()},
                   {"joints", joints}, {"limits", rows}, {"matched_baseline_margins_deg", matched},
                   {"ground_truth", truth != nullptr}};
  }
  std::ostringstream s;
  s << "trained on " << train_set.frames.size() << " frames, tested on " << test_set.frames.size() << " held-out frames; joints:";
  for (const auto& j : joints) s << " " << j;
  s << "\n";
  s << "fraction of held-out frames accepted and of probes rejected";
  if (truth != nullptr) s << " (in brackets: rejected among the probes that are truly invalid)";
  s << "\n";
  char line[256];
  std::snprintf(line, sizeof line, "%-30s %9s", "limits", "held-out");
  s << line;
  for (const auto& p : probes) {
    std::snprintf(line, sizeof line, truth != nullptr ? " %20s" : " %12s", (p.name + " (" + std::to_string(p.frames.frames.size()) + ")").c_str());
    s << line;
  }
  if (truth != nullptr) s << "  balanced-acc     IoU";
  s << "\n";
  for (const auto& r : scores) {
    std::snprintf(line, sizeof line, "%-30s %9s", r.name.c_str(), fixed(r.held_out_accepted).c_str());
    s << line;
    for (const auto& p : r.probes) {
      std::string cell = fixed(p.rejected);
      if (p.truly_invalid) cell += " [" + (p.truly_invalid_rejected ? fixed(*p.truly_invalid_rejected) : std::string("  -   ")) + "]";
      std::snprintf(line, sizeof line, truth != nullptr ? " %20s" : " %12s", cell.c_str());
      s << line;
    }
    if (r.truth) {
      std::snprintf(line, sizeof line, "  %12s %7s", fixed(r.truth->balanced_accuracy).c_str(), fixed(r.truth->iou).c_str());
      s << line;
    }
    s << "\n";
  }
  result.text = s.str();
  return result;
}

void EvaluationFlags::add_to(CLI::App& cmd) {
  cmd.add_flag("!--no-match", match, "do not add baselines widened to the learned model's held-out acceptance");
  cmd.add_option("--box-sequence", box_sequence, "Euler sequence of the per-axis box on 3-DOF joints")->capture_default_str();
  cmd.add_option("--uniform-probes", eval.uniform_probes, "uniform random probes")->capture_default_str();
  cmd.add_option("--extreme-probes", eval.extreme_probes, "probes 3° beyond the per-axis extremes")->capture_default_str();
  cmd.add_option("--near-probes", eval.near_probes, "probes per near margin")->capture_default_str();
  cmd.add_option("--recombined-probes", eval.recombined_probes, "recombined probes")->capture_default_str();
  cmd.add_option("--probe-seed", eval.seed, "seed of the probes")->capture_default_str();
}

void register_evaluate(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::vector<std::string> train, test;
    bool synthetic = false;
    std::size_t frames = 200000;
    bool json = false;
    EvaluationFlags eval;
    LearnFlags flags;
    InputFlags input;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("evaluate", "compare the learned hierarchical limits with baselines on held-out frames and probes");
  cmd->add_option("--train", st->train, "training inputs (pose tables or motion capture)")->check(CLI::ExistingFile);
  cmd->add_option("--test", st->test, "held-out inputs (other sessions or subjects)")->check(CLI::ExistingFile);
  cmd->add_flag("--synthetic", st->synthetic, "train and test on the built-in synthetic subject and score against its ground truth");
  cmd->add_option("--frames", st->frames, "--synthetic: training frames (test: a tenth as many)")->capture_default_str();
  cmd->add_flag("--json", st->json, "print the results as one JSON object");
  st->eval.add_to(*cmd);
  st->flags.add_to(*cmd);
  st->input.add_to(*cmd);
  cmd->callback([st, &g]() {
    if (st->synthetic == (!st->train.empty() || !st->test.empty())) {
      throw InvalidInputError("evaluate: give either --synthetic or both --train and --test");
    }
    if (!st->synthetic && (st->train.empty() || st->test.empty())) throw InvalidInputError("evaluate: --train and --test are both needed");
    limits::LearnOptions options = st->flags.resolve();
    std::vector<io::PoseTable> train, test;
    std::vector<std::string> train_paths;
    nlohmann::json inputs = nlohmann::json::object();
    const synthetic::SyntheticArm arm;
    if (st->synthetic) {
      if (st->frames < 1000) throw InvalidInputError("evaluate: --frames must be at least 1000");
      train.push_back(arm.sweep(st->frames, 1));
      test.push_back(arm.sweep(std::max<std::size_t>(st->frames / 10, 1000), 2));
      train_paths.push_back("synthetic");
    } else {
      const auto tr = load_inputs(st->train, st->input, g);
      const auto te = load_inputs(st->test, st->input, g);
      for (const auto& in : tr) {
        train.insert(train.end(), in.tables.begin(), in.tables.end());
        train_paths.insert(train_paths.end(), in.tables.size(), in.path);
      }
      for (const auto& in : te) test.insert(test.end(), in.tables.begin(), in.tables.end());
      inputs = {{"train", inputs_json(tr)}, {"test", inputs_json(te)}};
    }
    st->flags.apply_couplings(options, train);
    const std::optional<limits::MarginChoice> margin = st->flags.apply_margin(options, train, train_paths);
    const limits::JointLimitModel model = limits::learn_model(train, options);

    const synthetic::ArmTruth truth(arm);
    const EvaluationOutput r = evaluate_against_baselines(train, test, model, st->eval, st->synthetic ? &truth : nullptr);
    if (st->json) {
      nlohmann::json doc = r.json;
      doc["margin_deg"] = options.margin / kDeg;
      doc["margin_outward"] = options.margin_outward;
      doc["synthetic"] = st->synthetic;
      if (margin) doc["margin_selection"] = margin_json(*margin);
      if (!st->synthetic) doc["inputs"] = inputs;
      std::cout << doc.dump(2) << "\n";
      return;
    }
    if (margin) std::cout << margin_text(*margin);
    std::cout << margin_setting_text(options) << (st->synthetic ? "; built-in synthetic subject" : "")
              << "\n" << r.text;
  });
}

}  // namespace jointlimits::cli

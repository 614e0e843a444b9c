// jointlimits stereo-sequence MOTION -o DIR [...]: a synthetic stereo benchmark sequence from
// motion capture (docs/stereo-benchmark.md, docs/tracking.md).
// jointlimits track --model M DIR [-o OUT.bvh] [--csv OUT.csv] [--no-limits] [...]: tracks it.
#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "common.hpp"
#include "jointlimits/capture/inputs.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/io/atomic_file.hpp"
#include "jointlimits/io/bvh_write.hpp"
#include "jointlimits/io/point_cloud.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/synthetic/stereo.hpp"
#include "jointlimits/tracking/sequence.hpp"

namespace jointlimits::cli {
namespace {

namespace fs = std::filesystem;

// The clouds of a sequence folder (clouds.jlpc, else frame_*.ply in name order), or of a file.
std::vector<io::CloudFrame> read_clouds(const std::string& path, double rate) {
  const fs::path p(path);
  if (!fs::is_directory(p)) {
    if (p.extension() == ".ply") return {io::CloudFrame{0, 0.0, io::read_ply(path)}};
    return io::read_cloud_sequence(path);
  }
  if (fs::exists(p / "clouds.jlpc")) return io::read_cloud_sequence((p / "clouds.jlpc").string());
  std::vector<std::string> plys;
  for (const auto& e : fs::directory_iterator(p)) {
    if (e.path().extension() == ".ply") plys.push_back(e.path().string());
  }
  if (plys.empty()) throw InvalidInputError(path + ": no clouds.jlpc and no .ply files");
  std::sort(plys.begin(), plys.end());
  std::vector<io::CloudFrame> out;
  for (std::size_t i = 0; i < plys.size(); ++i) {
    out.push_back({static_cast<std::int64_t>(i), static_cast<double>(i) / rate, io::read_ply(plys[i])});
  }
  return out;
}

// sequence.json of `folder` when it is a sequence folder that has one.
std::optional<nlohmann::json> sequence_metadata(const std::string& folder) {
  const fs::path meta = fs::path(folder) / "sequence.json";
  if (!fs::is_directory(folder) || !fs::exists(meta)) return std::nullopt;
  try {
    return nlohmann::json::parse(io::read_file(meta.string()));
  } catch (const nlohmann::json::exception& e) {
    throw DataError(meta.string() + ": not valid JSON (" + e.what() + ")");
  }
}

// The rig's depth noise from the sequence folder's sequence.json, when it has one
// (docs/tracking.md, "Depth noise and radial residuals").
std::optional<tracking::DepthNoise> metadata_depth_noise(const std::string& folder, double surface_sigma) {
  const fs::path meta = fs::path(folder) / "sequence.json";
  if (!fs::is_directory(folder) || !fs::exists(meta)) return std::nullopt;
  return tracking::depth_noise_from_json(io::read_file(meta.string()), meta.string(), surface_sigma);
}

// sequence.json's rate_hz when `folder` is a sequence folder that has one.
std::optional<double> metadata_rate(const std::string& folder) {
  const std::optional<nlohmann::json> meta = sequence_metadata(folder);
  if (!meta) return std::nullopt;
  const nlohmann::json& j = *meta;
  const fs::path meta_path = fs::path(folder) / "sequence.json";
  const auto it = j.find("rate_hz");
  if (it == j.end() || !it->is_number() || !(it->get<double>() > 0.0)) throw DataError(meta_path.string() + ": /rate_hz: expected a positive number");
  return it->get<double>();
}

// Output files are checked before any is written, so that a run whose second output cannot be
// written leaves no first one behind.
void check_writable(const std::string& path) {
  if (path.empty() || path == "-") return;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent)) throw IoError(path + ": the folder " + parent.string() + " does not exist");
}

nlohmann::json summary_json(const tracking::TrackSummary& s, bool scored) {
  nlohmann::json j = {{"frames", s.frames},
                      {"invalid_frames", s.invalid_frames},
                      {"projected_frames", s.projected_frames},
                      {"start_projected_frames", s.start_projected_frames},
                      {"restarted_frames", s.restarted_frames},
                      {"searched_frames", s.searched_frames},
                      {"mean_ms", s.mean_ms},
                      {"max_ms", s.max_ms},
                      {"mean_iterations", s.mean_iterations}};
  if (scored) {
    j["elbow_error_mm"] = s.elbow_error_mm;
    j["wrist_error_mm"] = s.wrist_error_mm;
    j["floor_mm"] = s.floor_mm;
    j["failures"] = s.failures;
    j["shoulder_error_deg"] = s.shoulder_error_deg;
    j["twist_error_deg"] = s.twist_error_deg;
    j["over_twisted"] = s.over_twisted;
  }
  return j;
}

}  // namespace

void register_stereo_sequence(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::string input, output, asf;
    std::int64_t start = 0, frames = 100;
    double bvh_unit = 0.01;
    bool ply = false;
    synthetic::StereoSequenceOptions options;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("stereo-sequence",
                                     "make a synthetic stereo benchmark sequence (capsule body, one front camera, noisy points) from a "
                                     "skeleton motion (docs/stereo-benchmark.md)");
  cmd->add_option("motion", st->input, "skeleton motion (.bvh, .amc)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", st->output, "folder to write (clouds, ground_truth.csv, sequence.json, subject.json)")->required();
  cmd->add_option("--start", st->start, "first motion frame (index from 0)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--frames", st->frames, "benchmark frames")->check(CLI::Range(1, 100000));
  cmd->add_option("--rate", st->options.rate, "benchmark frame rate, Hz")->check(CLI::PositiveNumber);
  cmd->add_option("--source-rate", st->options.source_rate,
                  "frame rate of a motion that states none, Hz: required for AMC files (HDM05 and CMU record at 120)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", st->options.seed, "random seed (noise, outliers, holes, point choice)");
  cmd->add_option("--sigma-d", st->options.noise.sigma_disparity, "disparity noise σ_d, pixels")->check(CLI::NonNegativeNumber);
  cmd->add_option("--outliers", st->options.noise.outlier_fraction, "fraction of mismatched points")->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--points", st->options.noise.point_budget, "points per frame")->check(CLI::Range(1, 10000000));
  cmd->add_option("--holes", st->options.noise.hole_count, "round holes per frame")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--ply", st->ply, "one PLY file per frame instead of clouds.jlpc");
  cmd->add_option("--asf", st->asf, "ASF skeleton for an AMC motion (default: found next to it)");
  cmd->add_option("--bvh-unit", st->bvh_unit, "metres per BVH length unit")->check(CLI::PositiveNumber);
  cmd->callback([st, &g]() {
    capture::InputOptions io;
    io.asf = st->asf;
    io.bvh_length_unit = st->bvh_unit;
    const io::SkeletonMotion motion = capture::read_skeleton(st->input, io);
    const std::optional<capture::SkeletonMap> map = capture::SkeletonMap::detect(motion);
    if (!map) throw InvalidInputError(st->input + ": no built-in skeleton map fits this skeleton (docs/trc-bvh.md)");
    if (motion.rate <= 0.0 && !(st->options.source_rate > 0.0)) {
      throw InvalidInputError(st->input + ": the motion states no frame rate (an AMC file has none): give --source-rate (HDM05 and CMU: 120)");
    }
    if (motion.rate > 0.0 && st->options.source_rate > 0.0) {
      std::ostringstream stated;
      stated << std::setprecision(6) << motion.rate;
      throw InvalidInputError(st->input + ": the motion states its own frame rate (" + stated.str() +
                              " Hz); --source-rate is for motions that state none (AMC)");
    }
    const synthetic::StereoSequence seq = synthetic::make_stereo_sequence(motion, st->start, st->frames, st->options);
    const tracking::SubjectMotion subject = tracking::subject_motion(motion, *map);
    std::vector<std::int64_t> indices, numbers;
    for (const synthetic::StereoFrame& f : seq.frames) {
      indices.push_back(f.source_index);
      numbers.push_back(f.frame);
    }
    const std::string subject_json = tracking::truth_to_json(tracking::sequence_truth(subject, indices, numbers, st->input));
    // Clouds of an earlier sequence in the same folder would be read with these: removed first.
    if (fs::is_directory(st->output)) {
      for (const auto& e : fs::directory_iterator(st->output)) {
        const std::string name = e.path().filename().string();
        if (name == "clouds.jlpc" || (name.rfind("frame_", 0) == 0 && e.path().extension() == ".ply")) fs::remove(e.path());
      }
    }
    synthetic::write_stereo_sequence(seq, st->output, st->ply ? synthetic::CloudFiles::kPlyPerFrame : synthetic::CloudFiles::kSequenceFile);
    write_output((fs::path(st->output) / "subject.json").string(), subject_json);
    if (!g.quiet) {
      double points = 0.0;
      for (const synthetic::StereoFrame& f : seq.frames) points += static_cast<double>(f.cloud.points.cols());
      std::cout << st->output << ": " << seq.frames.size() << " frames at " << st->options.rate << " Hz from " << st->input << " (map "
                << map->name << "), " << number(points / static_cast<double>(seq.frames.size())) << " points per frame\n";
    }
  });
}

void register_track(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::string model, sequence, clouds, subject, bvh, csv;
    bool no_limits = false, json = false;
    int iterations = 8;
    int refit = tracking::TrackerParams{}.refit_iterations;
    int corrections = tracking::TrackerParams{}.limit_corrections;
    double root_prior = tracking::TrackerParams{}.root_prior;
    bool no_trunk_fit = false;
    bool no_project_start = false;
    bool depth_noise = false, radial = false;
    double surface_sigma = tracking::DepthNoise{}.surface_sigma;
    std::string prediction = "within-limits";
    int starts = 1;
    bool limb_search = false;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("track", "fit the soft-body upper body to a sequence of point clouds, with the joint limits as "
                                              "higher-priority constraints (docs/tracking.md)");
  cmd->add_option("sequence", st->sequence, "sequence folder (from stereo-sequence): clouds.jlpc or frame_*.ply, subject.json")->required();
  cmd->add_option("-m,--model", st->model, "joint-limit model (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--clouds", st->clouds, "clouds: a .jlpc sequence file, a folder of .ply files or one .ply (default: the sequence folder)");
  cmd->add_option("--subject", st->subject, "subject file: body dimensions, start pose, truth (default: SEQUENCE/subject.json)");
  cmd->add_option("-o,--output", st->bvh, "tracked motion (BVH)");
  cmd->add_option("--csv", st->csv, "per-frame report (CSV; '-' for stdout)");
  cmd->add_flag("--no-limits", st->no_limits, "the unconstrained tracker (limits only reported)");
  cmd->add_option("--max-iterations", st->iterations, "solver iterations per frame")->check(CLI::Range(1, 1000));
  cmd->add_option("--refit-iterations", st->refit, "with limits: iterations after a projection, inside the valid set (0: none)")
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--limit-corrections", st->corrections,
                  "with limits: steps of the limits alone that take a line-search trial back inside before it is judged (0: none)")
      ->check(CLI::Range(0, 100));
  cmd->add_flag("--no-project-start", st->no_project_start,
                "with limits: start each frame from its prediction even when that is invalid, instead of its projection");
  cmd->add_option("--prediction", st->prediction,
                  "each frame's start: within-limits (default: the last step repeated, each limited arm that is valid shortened to "
                  "stay valid; with --no-limits the same as constant-velocity), constant-velocity (the last step repeated) or previous "
                  "(the last result), or truth (a diagnostic: every frame from its true pose, frame 0 too)")
      ->check(CLI::IsMember({"within-limits", "constant-velocity", "previous", "truth"}));
  cmd->add_option("--starts", st->starts,
                  "starts fitted per frame, the best fit kept (docs/tracking.md): 1 the prediction; 2 also the previous result; 3 also "
                  "the plain constant-velocity prediction. A start equal to an earlier one is skipped; each other costs a fit")
      ->check(CLI::Range(1, 3));
  cmd->add_flag("--limb-search", st->limb_search,
                "one more start per frame: each limited arm moved to the rotations near its prediction that explain its points best "
                "(with limits, valid ones only), fitted when it moved an arm; for fast limbs (docs/tracking.md, \"Limb search\")");
  cmd->add_option("--root-prior", st->root_prior, "weight of the prior holding the thorax at its predicted pose, per metre and radian (0: none)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--no-trunk-fit", st->no_trunk_fit,
                "keep the default trunk instead of fitting it to the first cloud at the start pose (docs/tracking.md)");
  cmd->add_flag("--depth-noise", st->depth_noise,
                "weight the points by the stereo rig's depth noise, read from the sequence folder's sequence.json (docs/tracking.md: "
                "nearer the truth from the true pose, but tracks are lost more often)");
  cmd->add_option("--surface-sigma", st->surface_sigma, "with --depth-noise: the error in every direction, metres")
      ->check(CLI::PositiveNumber)
      ->needs("--depth-noise");
  cmd->add_flag("--radial-residuals", st->radial, "residuals: the radial distance instead of D / |grad D| (docs/tracking.md)");
  cmd->add_flag("--json", st->json, "print the summary as one JSON object on stdout");
  cmd->callback([st, &g]() {
    const auto model = std::make_shared<const limits::JointLimitModel>(limits::load_model(st->model));
    const std::string subject_path = st->subject.empty() ? (fs::path(st->sequence) / "subject.json").string() : st->subject;
    const tracking::SequenceTruth truth = tracking::read_truth(subject_path);
    if (truth.poses.empty()) throw InvalidInputError(subject_path + ": no frame");
    tracking::TrackerParams params{};
    params.enforce_limits = !st->no_limits;
    params.max_iterations = st->iterations;
    params.refit_iterations = st->refit;
    params.limit_corrections = st->corrections;
    params.project_start = !st->no_project_start;
    params.root_prior = st->root_prior;
    params.radial_residuals = st->radial;
    if (st->depth_noise) {
      params.depth_noise = metadata_depth_noise(st->sequence, st->surface_sigma);
      if (!params.depth_noise) throw InvalidInputError("track: --depth-noise needs the sequence folder's sequence.json (its camera and noise)");
    }
    if (st->csv == "-" && (st->json || !g.quiet)) {
      throw InvalidInputError("track: --csv - writes the CSV to stdout; add --quiet and leave out --json");
    }
    check_writable(st->csv);
    check_writable(st->bvh);
    // The clouds' rate: their folder's sequence.json, else the sequence's (PLY frames are timed
    // with it), else the spacing of the clouds' own times, else the benchmark's default.
    const std::string source = st->clouds.empty() ? st->sequence : st->clouds;
    const std::optional<double> stated = metadata_rate(source);
    const double read_rate = stated.value_or(metadata_rate(st->sequence).value_or(synthetic::StereoSequenceOptions{}.rate));
    const std::vector<io::CloudFrame> clouds = read_clouds(source, read_rate);
    const bool spaced = clouds.size() >= 2 && clouds[1].time > clouds[0].time;
    const double clouds_rate = stated.value_or(spaced ? 1.0 / (clouds[1].time - clouds[0].time) : read_rate);
    if (clouds.empty()) throw InvalidInputError(st->sequence + ": no cloud");
    // The body, its trunk fitted to the first cloud at the start pose unless asked not to
    // (tracking::sequence_body; the fit needs the cloud of the subject file's first frame).
    tracking::SequenceBody body = tracking::sequence_body(truth, clouds, !st->no_trunk_fit);
    if (!st->no_trunk_fit && !body.first_frame_matches && !g.quiet) {
      std::cerr << "jointlimits: warning: the first cloud (frame " << clouds.front().frame << ") is not the subject file's first frame ("
                << truth.frames.front() << "): the trunk is not fitted\n";
    }
    const std::optional<tracking::TrunkFit>& trunk = body.trunk;
    const tracking::Tracker tracker(std::move(body.body), model, params);
    bool scored = clouds.size() == truth.frames.size();
    for (std::size_t k = 0; scored && k < clouds.size(); ++k) scored = clouds[k].frame == truth.frames[k];
    if (!scored && !g.quiet) {
      std::cerr << "jointlimits: warning: the " << clouds.size() << " clouds do not match the " << truth.frames.size()
                << " frames of the subject file (count or frame numbers): not scored\n";
    }
    const tracking::Prediction prediction = st->prediction == "previous"            ? tracking::Prediction::kPrevious
                                            : st->prediction == "constant-velocity" ? tracking::Prediction::kConstantVelocity
                                            : st->prediction == "truth"             ? tracking::Prediction::kTruth
                                                                                    : tracking::Prediction::kWithinLimits;
    if (prediction == tracking::Prediction::kTruth && !scored) throw InvalidInputError("track: --prediction truth needs clouds that match the subject file's frames");
    const tracking::TrackRun run = tracking::track_sequence(tracker, truth.poses.front(), clouds, scored ? &truth : nullptr, prediction, st->starts,
                                                            st->limb_search ? std::optional<tracking::LimbSearch>(tracking::LimbSearch{})
                                                                            : std::nullopt);
    // Every output is built before any is written.
    const std::string csv = tracking::track_csv(tracker, run);
    std::string bvh;
    if (!st->bvh.empty()) {
      std::vector<kinematics::BodyPose> poses;
      for (const tracking::TrackedFrame& f : run.frames) poses.push_back(f.fit.pose);
      bvh = io::format_bvh(tracking::skeleton_motion(tracker.body(), poses, clouds_rate, st->sequence));
    }
    if (!st->csv.empty()) write_output(st->csv, csv);
    if (!st->bvh.empty()) write_output(st->bvh, bvh);
    const tracking::TrackSummary& s = run.summary;
    if (st->json) {
      nlohmann::json j = summary_json(s, scored);
      j["limits"] = !st->no_limits;
      j["sequence"] = st->sequence;
      j["depth_noise"] = params.depth_noise.has_value();
      j["radial_residuals"] = params.radial_residuals;
      j["starts"] = st->starts;
      j["limb_search"] = st->limb_search;
      if (trunk) {
        j["trunk_fit"] = {{"points", trunk->points}, {"iterations", trunk->iterations}, {"cost_before", trunk->cost_before},
                          {"cost_after", trunk->cost_after}};
      }
      std::cout << j.dump() << "\n";
    } else if (!g.quiet) {
      if (trunk) {
        std::cout << st->sequence << ": trunk fitted to the first cloud (" << trunk->points << " points, cost " << number(trunk->cost_before)
                  << " -> " << number(trunk->cost_after) << ")\n";
      }
      std::cout << st->sequence << ": points weighted " << (params.depth_noise ? "by the rig's depth noise (sequence.json)" : "alike") << "\n";
      std::cout << st->sequence << ": " << s.frames << " frames, " << (st->no_limits ? "without" : "with") << " limits: "
                << s.invalid_frames << " invalid under the model";
      if (scored) {
        std::cout << ", elbow " << number(s.elbow_error_mm) << " mm, wrist " << number(s.wrist_error_mm) << " mm (model floor "
                  << number(s.floor_mm) << " mm), " << s.failures << " failures (> 10 cm), shoulder "
                  << number(s.shoulder_error_deg) << " deg, forearm twist " << number(s.twist_error_deg) << " deg off ("
                  << s.over_twisted << " over-twisted)";
      }
      std::cout << ", " << number(s.mean_ms) << " ms per frame (max " << number(s.max_ms) << "), " << number(s.mean_iterations)
                << " iterations\n";
    }
  });
}

}  // namespace jointlimits::cli

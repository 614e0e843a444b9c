// End-to-end tests of `jointlimits stereo-sequence` and `jointlimits track` (docs/tracking.md,
// docs/stereo-benchmark.md). Like cli_test.cpp they run the built binary (JOINTLIMITS_CLI) and need
// no shared data (but one, on an HDM05 AMC clip, skipped without it): each test writes a small
// Bandai-Namco-like BVH (the built-in "bandai-namco-bvh" map: Hips, Spine, Chest, Neck, Head,
// Shoulder/UpperArm/LowerArm/Hand and UpperLeg/LowerLeg/Foot per side, centimetres, T-pose rest, 60
// frames at 30 fps of both arms slowly abducting and bending) and a small model of the synthetic
// subject (synth + learn).
#include <gtest/gtest.h>

#include <fstream>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/cli_support.hpp"
#include "support/bandai_bvh.hpp"
#include "jointlimits/io/bvh.hpp"
#include "jointlimits/io/point_cloud.hpp"
#include "jointlimits/testing/data.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {


using namespace jointlimits::cli_test;  // Result, slurp, spit, split, lines_of, contains, CommandRunner

// The per-frame CSV's fixed leading columns (sequence.hpp, track_csv).
const std::vector<std::string> kLeading{"frame", "time",  "points",    "iterations", "milliseconds",
                                        "cost",  "inliers", "valid", "projected",  "start_projected"};
const std::vector<std::string> kMargins{"right_shoulder.margin", "right_elbow.margin", "left_shoulder.margin", "left_elbow.margin"};
// With truth, the last columns but the start kept (track --starts), which always comes last.
const std::vector<std::string> kTrailing{"right_elbow.error_mm", "right_wrist.error_mm", "left_elbow.error_mm",
                                         "left_wrist.error_mm",  "max_error_mm",         "failure", "start"};

// A Bandai-Namco-like skeleton (support/bandai_bvh.hpp), with legs, every joint "Zrotation
// Xrotation Yrotation", the root also "X/Y/Zposition". Per frame f
// (30 fps), the upper arms are lowered from the T-pose by 45°–65° about z and the elbows bent
// by 25°–70° about the forearm's y (forwards), slowly (a 2 s period).
std::string bandai_bvh(int frames) {
  std::ostringstream h;
  h << jointlimits::test_support::bandai_hierarchy("Zrotation Xrotation Yrotation", true);
  h << "MOTION\nFrames: " << frames << "\nFrame Time: 0.0333333333333\n";
  h << std::fixed << std::setprecision(4);
  for (int f = 0; f < frames; ++f) {
    const double phase = 2.0 * std::numbers::pi * (f / 30.0) / 2.0;
    // Joint order: Hips Spine Chest Neck Head Shoulder_L UpperArm_L LowerArm_L Hand_L Shoulder_R
    // UpperArm_R LowerArm_R Hand_R, then the legs (zeros).
    std::vector<double> v{0.0, 95.0, 0.0, 0.0, 0.0, 0.0};
    v.insert(v.end(), 12, 0.0);  // Spine, Chest, Neck, Head
    const double abd_l = 50.0 + 15.0 * std::sin(phase), flex_l = 40.0 + 25.0 * std::sin(phase);
    const double abd_r = 55.0 + 10.0 * std::cos(phase), flex_r = 50.0 + 20.0 * std::cos(phase);
    for (double x : {0.0, 0.0, 0.0, -abd_l, 0.0, 0.0, 0.0, 0.0, -flex_l, 0.0, 0.0, 0.0}) v.push_back(x);
    for (double x : {0.0, 0.0, 0.0, abd_r, 0.0, 0.0, 0.0, 0.0, flex_r, 0.0, 0.0, 0.0}) v.push_back(x);
    v.insert(v.end(), 18, 0.0);  // legs
    for (std::size_t i = 0; i < v.size(); ++i) h << (i ? " " : "") << v[i];
    h << "\n";
  }
  return h.str();
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  [[nodiscard]] std::size_t column(const std::string& name) const {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  }
  [[nodiscard]] double number(std::size_t row, const std::string& name) const { return std::stod(rows.at(row).at(column(name))); }
};

Csv parse_csv(const std::string& text) {
  Csv c;
  const std::vector<std::string> lines = lines_of(text);
  if (lines.empty()) return c;
  c.header = split(lines[0], ',');
  for (std::size_t i = 1; i < lines.size(); ++i) c.rows.push_back(split(lines[i], ','));
  return c;
}

class TrackCli : public CliFixture {
 protected:

  /// A failure: exit code ≠ 0, nothing on stdout, one line on stderr naming `file`.
  Result fails(const std::vector<std::string>& args, const std::string& file) {
    Result r = CliFixture::fails(args);
    EXPECT_TRUE(contains(r.err, file)) << "the error does not name " << file << ":\n" << describe(r);
    return r;
  }

  static json parse_object(const Result& r) {
    try {
      json j = json::parse(r.out);
      EXPECT_TRUE(j.is_object()) << r.out.substr(0, 2000);
      return j.is_object() ? j : json::object();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "stdout is not one JSON document: " << e.what() << "\n" << r.out.substr(0, 2000);
      return json::object();
    }
  }

  /// The motion file (60 frames at 30 fps).
  std::string motion() {
    const std::string p = path("arms.bvh");
    if (!fs::exists(p)) spit(p, bandai_bvh(60));
    return p;
  }

  /// A small model of both joints of the synthetic subject.
  std::string model() {
    const std::string m = path("model.json");
    if (fs::exists(m)) return m;
    ok({"synth", "-o", path("train.csv"), "--frames", "20000", "--seed", "1"});
    ok({"learn", path("train.csv"), "-o", m});
    return m;
  }

  /// `stereo-sequence` of 5 frames (plus `extra` options) into folder `name`.
  std::string sequence(const std::string& name = "seq", const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args{"stereo-sequence", motion(), "-o", path(name), "--frames", "5"};
    args.insert(args.end(), extra.begin(), extra.end());
    ok(args);
    return path(name);
  }

};

TEST_F(TrackCli, StereoSequenceWritesCloudsTruthSequenceAndSubject) {
  const std::string seq = sequence();
  for (const char* f : {"clouds.jlpc", "ground_truth.csv", "sequence.json", "subject.json"}) {
    EXPECT_TRUE(fs::is_regular_file(fs::path(seq) / f)) << f;
  }
  const auto clouds = jointlimits::io::read_cloud_sequence((fs::path(seq) / "clouds.jlpc").string());
  ASSERT_EQ(clouds.size(), 5u);
  for (std::size_t k = 0; k < clouds.size(); ++k) {
    EXPECT_EQ(clouds[k].frame, static_cast<std::int64_t>(k));
    EXPECT_NEAR(clouds[k].time, static_cast<double>(k) / 14.0, 1e-12);
    EXPECT_EQ(clouds[k].points.cols(), 3000);  // the default point budget
  }
  EXPECT_EQ(lines_of(slurp(fs::path(seq) / "ground_truth.csv")).size(), 6u);  // header + 5 rows
  const json subject = json::parse(slurp(fs::path(seq) / "subject.json"));
  EXPECT_EQ(subject.at("format"), "jointlimits-tracking-subject");
  ASSERT_EQ(subject.at("frames").size(), 5u);
  // The body measured on the skeleton: shoulders 18 cm apart from the midline, upper arm 28 cm,
  // forearm 25 cm (the BVH offsets).
  EXPECT_NEAR(subject.at("dimensions").at("shoulder_width").get<double>(), 0.18, 1e-6);
  EXPECT_NEAR(subject.at("dimensions").at("upper_arm").get<double>(), 0.28, 1e-6);
  EXPECT_NEAR(subject.at("dimensions").at("forearm").get<double>(), 0.25, 1e-6);
  // The head's centre: the skull base (Head, 10 cm up and 1 cm forward of Neck) carried 8.5 cm
  // farther, scaled by the 28 cm upper arm; no lateral part, so the two offsets keep its length.
  const double head_depth = subject.at("dimensions").at("head_depth").get<double>();
  const double head_height = subject.at("dimensions").at("head_height").get<double>();
  EXPECT_NEAR(std::hypot(head_depth, head_height), std::hypot(0.10, 0.01) + 0.085 * 0.28 / 0.27, 1e-6);
  EXPECT_GT(head_height, 0.18);
  EXPECT_GT(head_depth, 0.0);  // forward: the Head joint is 1 cm in front of the Neck
  const json sj = json::parse(slurp(fs::path(seq) / "sequence.json"));
  EXPECT_TRUE(sj.is_object());
}

TEST_F(TrackCli, TrackWritesCsvBvhAndJsonThatAgree) {
  const std::string seq = sequence(), m = model();
  const std::string csv_path = path("out.csv"), bvh_path = path("out.bvh");
  const json j = parse_object(ok({"track", seq, "--model", m, "--csv", csv_path, "-o", bvh_path, "--json"}));
  EXPECT_EQ(j.value("frames", -1), 5);
  EXPECT_EQ(j.value("limits", false), true);
  ASSERT_TRUE(j.contains("elbow_error_mm")) << j.dump();  // scored: one truth frame per cloud
  const int invalid = j.value("invalid_frames", -1);

  const Csv csv = parse_csv(slurp(csv_path));
  ASSERT_GE(csv.header.size(), kLeading.size() + kMargins.size() + kTrailing.size());
  EXPECT_TRUE(std::equal(kLeading.begin(), kLeading.end(), csv.header.begin())) << lines_of(slurp(csv_path))[0];
  EXPECT_TRUE(std::equal(kMargins.begin(), kMargins.end(), csv.header.begin() + static_cast<std::ptrdiff_t>(kLeading.size())));
  EXPECT_TRUE(std::equal(kTrailing.begin(), kTrailing.end(), csv.header.end() - static_cast<std::ptrdiff_t>(kTrailing.size())));
  ASSERT_EQ(csv.rows.size(), 5u);
  int invalid_rows = 0;
  double elbow_sum = 0.0;
  for (std::size_t k = 0; k < csv.rows.size(); ++k) {
    SCOPED_TRACE("row " + std::to_string(k));
    ASSERT_EQ(csv.rows[k].size(), csv.header.size());
    EXPECT_EQ(csv.rows[k][0], std::to_string(k));
    EXPECT_NEAR(csv.number(k, "time"), static_cast<double>(k) / 14.0, 1e-12);
    EXPECT_EQ(csv.number(k, "points"), 3000.0);
    const std::string valid = csv.rows[k][csv.column("valid")];
    ASSERT_TRUE(valid == "0" || valid == "1") << valid;
    // valid iff every limited joint's margin is ≥ 0.
    double margin = 1e300;
    for (const std::string& c : kMargins) margin = std::min(margin, csv.number(k, c));
    EXPECT_EQ(valid == "1", margin >= 0.0) << "smallest margin " << margin;
    invalid_rows += valid == "0" ? 1 : 0;
    double worst = 0.0;
    for (std::size_t e = 0; e < 4; ++e) worst = std::max(worst, csv.number(k, kTrailing[e]));
    EXPECT_DOUBLE_EQ(csv.number(k, "max_error_mm"), worst);
    EXPECT_EQ(csv.rows[k].back(), worst > 100.0 ? "1" : "0");
    elbow_sum += 0.5 * (csv.number(k, "right_elbow.error_mm") + csv.number(k, "left_elbow.error_mm"));
  }
  EXPECT_EQ(invalid_rows, invalid);
  EXPECT_NEAR(j.at("elbow_error_mm").get<double>(), elbow_sum / 5.0, 1e-9 * (1.0 + elbow_sum));
  // The forearm-twist error of the summary is the CSV's a2 against the true a2, wrapped.
  double twist_sum = 0.0;
  int over = 0;
  for (std::size_t k = 0; k < csv.rows.size(); ++k) {
    for (const char* elbow : {"right_elbow", "left_elbow"}) {
      const std::string a2 = std::string(elbow) + ".a2_deg";
      const double d = std::abs(std::remainder(csv.number(k, a2) - csv.number(k, "true_" + a2), 360.0));
      twist_sum += d;
      over += d > 90.0 ? 1 : 0;
    }
  }
  EXPECT_NEAR(j.at("twist_error_deg").get<double>(), twist_sum / 10.0, 1e-6);
  EXPECT_EQ(j.value("over_twisted", -1), over);
  EXPECT_GE(j.at("shoulder_error_deg").get<double>(), 0.0);

  // The BVH: 5 frames of the tracked body; its elbows and wrists are where the CSV's errors say.
  const jointlimits::io::SkeletonMotion bvh = jointlimits::io::read_bvh(bvh_path);
  ASSERT_EQ(bvh.frames(), 5);
  EXPECT_EQ(bvh.joints.front().name, "thorax");
  const json subject = json::parse(slurp(fs::path(seq) / "subject.json"));
  for (std::int64_t k = 0; k < 5; ++k) {
    const Eigen::Matrix3Xd p = bvh.joint_positions(k);
    for (std::size_t e = 0; e < 4; ++e) {
      const std::string joint = split(kTrailing[e], '.')[0];
      const int i = bvh.find(joint);
      ASSERT_GE(i, 0) << joint;
      const json& t = subject.at("frames").at(static_cast<std::size_t>(k)).at("joints").at(joint);
      const Eigen::Vector3d truth(t.at(0).get<double>(), t.at(1).get<double>(), t.at(2).get<double>());
      EXPECT_NEAR(1000.0 * (p.col(i) - truth).norm(), csv.number(static_cast<std::size_t>(k), kTrailing[e]), 1e-3)
          << joint << " at frame " << k;
    }
  }
}

TEST_F(TrackCli, NoLimitsTracksAndStillReportsTheLimits) {
  auto held_root_json = [&](const std::string& seq, const std::string& m) { return parse_object(ok({"track", seq, "--model", m, "--json"})); };
  const std::string seq = sequence(), m = model();
  const std::string csv_path = path("free.csv");
  const json j = parse_object(ok({"track", seq, "--model", m, "--csv", csv_path, "--no-limits", "--json"}));
  EXPECT_EQ(j.value("frames", -1), 5);
  EXPECT_EQ(j.value("limits", true), false);
  EXPECT_EQ(j.value("projected_frames", -1), 0);  // nothing is projected without enforcement
  EXPECT_EQ(j.value("start_projected_frames", -1), 0);
  const Csv csv = parse_csv(slurp(csv_path));
  ASSERT_EQ(csv.rows.size(), 5u);
  int invalid_rows = 0;
  for (std::size_t k = 0; k < csv.rows.size(); ++k) {
    for (const std::string& c : kMargins) EXPECT_TRUE(std::isfinite(csv.number(k, c))) << c;
    EXPECT_EQ(csv.rows[k][csv.column("projected")], "0");
    EXPECT_EQ(csv.rows[k][csv.column("start_projected")], "0");
    invalid_rows += csv.rows[k][csv.column("valid")] == "0" ? 1 : 0;
  }
  EXPECT_EQ(invalid_rows, j.value("invalid_frames", -1));
  EXPECT_FALSE(fs::exists(path("free.bvh")));
  // Refit steps after a projection: any count ≥ 0 runs, a negative one is refused.
  const json none = parse_object(ok({"track", seq, "--model", m, "--refit-iterations", "0", "--json"}));
  EXPECT_EQ(none.value("frames", -1), 5);
  const Result bad = run({"track", seq, "--model", m, "--refit-iterations", "-1"});
  EXPECT_NE(bad.code, 0);
  EXPECT_TRUE(contains(bad.err, "--refit-iterations")) << describe(bad);
  // The line search's limit corrections and the start's projection can be switched off; a
  // negative count is refused.
  const json uncorrected = parse_object(ok({"track", seq, "--model", m, "--limit-corrections", "0", "--no-project-start", "--json"}));
  EXPECT_EQ(uncorrected.value("frames", -1), 5);
  EXPECT_EQ(uncorrected.value("start_projected_frames", -1), 0);
  for (const char* prediction : {"within-limits", "constant-velocity", "previous"}) {
    EXPECT_EQ(parse_object(ok({"track", seq, "--model", m, "--prediction", prediction, "--json"})).value("frames", -1), 5) << prediction;
  }
  // Several starts: the CSV's start column names the kept one, the summary counts the frames kept
  // from another start; frames 0 and 1 have one start only; 4 starts are refused.
  const std::string starts_csv = path("starts.csv");
  const json three = parse_object(ok({"track", seq, "--model", m, "--starts", "3", "--csv", starts_csv, "--json"}));
  EXPECT_EQ(three.value("frames", -1), 5);
  const Csv sc = parse_csv(slurp(starts_csv));
  ASSERT_EQ(sc.rows.size(), 5u);
  int restarted = 0;
  for (std::size_t k = 0; k < sc.rows.size(); ++k) {
    const std::string& start = sc.rows[k][sc.column("start")];
    EXPECT_TRUE(start == "0" || start == "1" || start == "2") << start;
    if (k < 2) {
      EXPECT_EQ(start, "0") << k;
    }
    restarted += start != "0" ? 1 : 0;
  }
  EXPECT_EQ(restarted, three.value("restarted_frames", -1));
  EXPECT_EQ(parse_object(ok({"track", seq, "--model", m, "--json"})).value("restarted_frames", -1), 0);
  EXPECT_EQ(three.value("starts", -1), 3);
  EXPECT_EQ(three.value("limb_search", true), false);
  // The limb search: one more start from frame 1 on, labelled 3 when its fit is kept.
  const std::string search_csv = path("search.csv");
  const json searched = parse_object(ok({"track", seq, "--model", m, "--limb-search", "--csv", search_csv, "--json"}));
  EXPECT_EQ(searched.value("frames", -1), 5);
  EXPECT_EQ(searched.value("limb_search", false), true);
  const Csv lc = parse_csv(slurp(search_csv));
  ASSERT_EQ(lc.rows.size(), 5u);
  int kept = 0;
  for (std::size_t k = 0; k < lc.rows.size(); ++k) {
    const std::string& start = lc.rows[k][lc.column("start")];
    EXPECT_TRUE(start == "0" || start == "3") << start;
    if (k == 0) {
      EXPECT_EQ(start, "0");
    }
    kept += start == "3" ? 1 : 0;
  }
  EXPECT_EQ(kept, searched.value("restarted_frames", -1));
  // The search moved an arm on some frame (its start was fitted): the flag took effect.
  EXPECT_GT(searched.value("searched_frames", -1), 0);
  EXPECT_GE(searched.value("searched_frames", -1), kept);
  EXPECT_EQ(three.value("searched_frames", -1), 0);
  const Result bad_starts = run({"track", seq, "--model", m, "--starts", "4"});
  EXPECT_NE(bad_starts.code, 0);
  EXPECT_TRUE(contains(bad_starts.err, "--starts")) << describe(bad_starts);
  // With --depth-noise the rig's noise is read from the sequence folder's sequence.json; the
  // residuals are radial with --radial-residuals; each changes the fit.
  const json plain = held_root_json(seq, m);
  EXPECT_EQ(plain.value("depth_noise", true), false);
  EXPECT_EQ(plain.value("radial_residuals", true), false);
  const json weighted = parse_object(ok({"track", seq, "--model", m, "--depth-noise", "--json"}));
  EXPECT_EQ(weighted.value("depth_noise", false), true);
  EXPECT_NE(weighted.value("elbow_error_mm", -1.0), plain.value("elbow_error_mm", -1.0));
  const json radial = parse_object(ok({"track", seq, "--model", m, "--radial-residuals", "--json"}));
  EXPECT_EQ(radial.value("radial_residuals", false), true);
  EXPECT_NE(radial.value("elbow_error_mm", -1.0), plain.value("elbow_error_mm", -1.0));
  const Result bad_sigma = run({"track", seq, "--model", m, "--depth-noise", "--surface-sigma", "0"});
  EXPECT_NE(bad_sigma.code, 0);
  EXPECT_TRUE(contains(bad_sigma.err, "--surface-sigma")) << describe(bad_sigma);
  // Every frame from its true pose (a diagnostic).
  const std::string truth_csv = path("truth.csv"), plain_csv = path("plain.csv");
  const json from_truth = parse_object(ok({"track", seq, "--model", m, "--prediction", "truth", "--csv", truth_csv, "--json"}));
  EXPECT_EQ(from_truth.value("frames", -1), 5);
  ok({"track", seq, "--model", m, "--csv", plain_csv});
  const Csv tc = parse_csv(slurp(truth_csv)), pc = parse_csv(slurp(plain_csv));
  ASSERT_EQ(tc.rows.size(), 5u);
  ASSERT_EQ(pc.rows.size(), 5u);
  // Frame 0 starts at the truth in both; the later frames start elsewhere when tracked.
  EXPECT_EQ(tc.number(0, "right_elbow.error_mm"), pc.number(0, "right_elbow.error_mm"));
  bool differs = false;
  for (std::size_t k = 1; k < 5; ++k) differs = differs || tc.number(k, "right_wrist.error_mm") != pc.number(k, "right_wrist.error_mm");
  EXPECT_TRUE(differs);
  const Result lone_sigma = run({"track", seq, "--model", m, "--surface-sigma", "0.003"});
  EXPECT_NE(lone_sigma.code, 0);  // --surface-sigma without --depth-noise
  EXPECT_TRUE(contains(lone_sigma.err, "--depth-noise")) << describe(lone_sigma);
  // A malformed camera in sequence.json is named with its place, and nothing is written.
  const std::string broken = path("broken_seq");
  fs::create_directories(broken);
  for (const char* f : {"clouds.jlpc", "subject.json"}) fs::copy_file(fs::path(seq) / f, fs::path(broken) / f);
  json meta = json::parse(slurp(fs::path(seq) / "sequence.json"));
  meta["camera"]["focal_px"] = "525";
  {
    std::ofstream out(fs::path(broken) / "sequence.json");
    out << meta.dump();
  }
  const Result bad_camera = run({"track", broken, "--model", m, "--depth-noise", "--csv", path("broken.csv")});
  EXPECT_NE(bad_camera.code, 0);
  EXPECT_TRUE(contains(bad_camera.err, "/camera/focal_px")) << describe(bad_camera);
  EXPECT_FALSE(fs::exists(path("broken.csv")));
  EXPECT_EQ(run({"track", broken, "--model", m, "--json"}).code, 0);  // the camera is read only for --depth-noise
  fs::remove(fs::path(broken) / "sequence.json");
  const Result no_rig = run({"track", broken, "--model", m, "--depth-noise"});
  EXPECT_NE(no_rig.code, 0);
  EXPECT_TRUE(contains(no_rig.err, "sequence.json")) << describe(no_rig);
  const Result bad_prediction = run({"track", seq, "--model", m, "--prediction", "linear"});
  EXPECT_NE(bad_prediction.code, 0);
  EXPECT_TRUE(contains(bad_prediction.err, "--prediction")) << describe(bad_prediction);
  const Result bad_corrections = run({"track", seq, "--model", m, "--limit-corrections", "-1"});
  EXPECT_NE(bad_corrections.code, 0);
  EXPECT_TRUE(contains(bad_corrections.err, "--limit-corrections")) << describe(bad_corrections);
  // The root prior: 0 (none) runs, and the thorax then moves more freely than with the default,
  // so the errors differ; a negative weight is refused.
  const json held_root = parse_object(ok({"track", seq, "--model", m, "--json"}));
  const json free_root = parse_object(ok({"track", seq, "--model", m, "--root-prior", "0", "--json"}));
  EXPECT_EQ(free_root.value("frames", -1), 5);
  EXPECT_NE(free_root.value("elbow_error_mm", -1.0), held_root.value("elbow_error_mm", -1.0));
  // The trunk is fitted to the first cloud unless --no-trunk-fit, and the summary says so.
  ASSERT_TRUE(held_root.contains("trunk_fit")) << held_root.dump();
  EXPECT_GT(held_root["trunk_fit"].value("points", 0), 0);
  EXPECT_LE(held_root["trunk_fit"].value("cost_after", 1e9), held_root["trunk_fit"].value("cost_before", 0.0));
  const json default_trunk = parse_object(ok({"track", seq, "--model", m, "--no-trunk-fit", "--json"}));
  EXPECT_FALSE(default_trunk.contains("trunk_fit"));
  EXPECT_NE(default_trunk.value("elbow_error_mm", -1.0), held_root.value("elbow_error_mm", -1.0));
  const Result bad_prior = run({"track", seq, "--model", m, "--root-prior", "-1"});
  EXPECT_NE(bad_prior.code, 0);
  EXPECT_TRUE(contains(bad_prior.err, "--root-prior")) << describe(bad_prior);
}

// The tracked BVH plays at the sequence's rate (sequence.json, the clouds' times), not 14 Hz.
TEST_F(TrackCli, TrackedBvhHasTheSequenceRate) {
  const std::string seq = sequence("seq7", {"--rate", "7"}), m = model();
  ok({"--quiet", "track", seq, "--model", m, "-o", path("out.bvh")});
  const jointlimits::io::SkeletonMotion bvh = jointlimits::io::read_bvh(path("out.bvh"));
  EXPECT_EQ(bvh.frames(), 5);
  EXPECT_NEAR(bvh.rate, 7.0, 1e-9);
}

TEST_F(TrackCli, MissingSubjectFailsNamingItAndWritesNothing) {
  const std::string seq = sequence(), m = model();
  fs::remove(fs::path(seq) / "subject.json");
  fails({"track", seq, "--model", m, "--csv", path("out.csv"), "-o", path("out.bvh")}, "subject.json");
  EXPECT_FALSE(fs::exists(path("out.csv")));
  EXPECT_FALSE(fs::exists(path("out.bvh")));
}

TEST_F(TrackCli, TruncatedCloudsFailNamingThemAndWriteNothing) {
  const std::string seq = sequence(), m = model();
  const fs::path clouds = fs::path(seq) / "clouds.jlpc";
  const std::string bytes = slurp(clouds);
  ASSERT_GT(bytes.size(), 100000u);
  spit(clouds, bytes.substr(0, bytes.size() * 2 / 3));  // mid-way through frame 3
  fails({"track", seq, "--model", m, "--csv", path("out.csv"), "-o", path("out.bvh")}, clouds.string());
  EXPECT_FALSE(fs::exists(path("out.csv")));
  EXPECT_FALSE(fs::exists(path("out.bvh")));
}

TEST_F(TrackCli, MoreFramesThanTheMotionHoldsFailsAndWritesNoFolder) {
  // 60 frames at 30 fps span 59/30 s: 28 frames at 14 Hz fit, 29 do not.
  const std::string bvh = motion();
  ok({"--quiet", "stereo-sequence", bvh, "-o", path("fits"), "--frames", "28"});
  const Result r = fails({"stereo-sequence", bvh, "-o", path("long"), "--frames", "29"}, bvh);
  EXPECT_TRUE(contains(r.err, "28")) << "the error should say how many frames fit:\n" << describe(r);
  EXPECT_FALSE(fs::exists(path("long")));
}

// An AMC motion states no frame rate: stereo-sequence asks for --source-rate, naming the file,
// writes nothing without it, and resamples at it; a BVH, which states its own, refuses it.
TEST_F(TrackCli, AmcMotionsNeedTheSourceRateAndBvhMotionsRefuseIt) {
  const auto amc = jointlimits::testing::data_file("amc/hdm05/HDM_bd_grabHighR_001_120.amc");
  if (!amc || !jointlimits::testing::data_file("amc/hdm05/HDM_bd.asf")) GTEST_SKIP() << "shared data not available";
  const Result r = fails({"stereo-sequence", amc->string(), "-o", path("no_rate"), "--frames", "5"}, amc->string());
  EXPECT_TRUE(contains(r.err, "--source-rate")) << describe(r);
  EXPECT_FALSE(fs::exists(path("no_rate")));
  ok({"--quiet", "stereo-sequence", amc->string(), "-o", path("amc"), "--frames", "5", "--source-rate", "120"});
  const json sj = json::parse(slurp(fs::path(path("amc")) / "sequence.json"));
  EXPECT_EQ(sj.at("source_rate_hz").get<double>(), 120.0);
  // Frame k shows the motion's frame round(k · 120 / 14).
  const Csv truth = parse_csv(slurp(fs::path(path("amc")) / "ground_truth.csv"));
  ASSERT_LT(truth.column("source_frame"), truth.header.size());
  ASSERT_EQ(truth.rows.size(), 5u);
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(truth.number(k, "source_frame") - truth.number(0, "source_frame"), std::round(static_cast<double>(k) * 120.0 / 14.0)) << k;
  }
  const std::string bvh = motion();
  const Result b = fails({"stereo-sequence", bvh, "-o", path("bvh_rate"), "--frames", "5", "--source-rate", "120"}, bvh);
  EXPECT_TRUE(contains(b.err, "states its own frame rate")) << describe(b);
  EXPECT_FALSE(fs::exists(path("bvh_rate")));
}

// Outputs are all or nothing: an unwritable BVH path leaves no CSV behind.
TEST_F(TrackCli, UnwritableBvhLeavesNoCsv) {
  const std::string seq = sequence(), m = model();
  const Result r = run({"track", seq, "--model", m, "--csv", path("out.csv"), "-o", path("no/such/dir/out.bvh")});
  EXPECT_NE(r.code, 0) << describe(r);
  EXPECT_TRUE(contains(r.err, "out.bvh")) << describe(r);
  EXPECT_FALSE(fs::exists(path("out.csv"))) << "the CSV was written although the run failed";
}

}  // namespace

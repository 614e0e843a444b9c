// End-to-end tests of the jointlimits command-line tool: they run the built binary (its path is
// the compile definition JOINTLIMITS_CLI) through the shell, with stdout and stderr redirected
// to files in a per-test temporary directory, and check exit codes, files and output.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/cli_support.hpp"
#include "jointlimits/solver/projection.hpp"
#include "jointlimits/testing/data.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {


using namespace jointlimits::cli_test;  // Result, slurp, spit, shell_quote, split, lines_of, contains


/// The per-frame CSV: header cells and rows of cells.
struct PerFrame {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  [[nodiscard]] std::size_t column(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? header.size() : static_cast<std::size_t>(it - header.begin());
  }
};

PerFrame parse_per_frame(const std::string& text) {
  PerFrame pf;
  const std::vector<std::string> lines = lines_of(text);
  if (lines.empty()) return pf;
  pf.header = split(lines[0], ',');
  for (std::size_t i = 1; i < lines.size(); ++i) pf.rows.push_back(split(lines[i], ','));
  return pf;
}

/// Counts from a per-frame CSV, to compare with the JSON summary.
struct Counts {
  std::int64_t evaluated = 0, valid = 0, missing = 0;
};

/// Checks every row of a one-input per-frame CSV against the JSON summary of the same check:
/// the frame is evaluated iff a joint is known, valid iff every known joint is, a joint's F and
/// valid cells are both empty or both set, valid iff F ≥ iso, and the totals agree.
void expect_per_frame_agrees(const PerFrame& pf, const json& summary, const std::vector<std::string>& joints,
                             double iso) {
  ASSERT_GE(pf.header.size(), 2u);
  ASSERT_EQ(pf.header[0], "frame");
  ASSERT_EQ(pf.header[1], "valid");
  ASSERT_GE(pf.header.size(), 3u);
  ASSERT_EQ(pf.header[2], "failed");
  Counts frame_counts;
  std::vector<Counts> joint_counts(joints.size());
  for (std::size_t r = 0; r < pf.rows.size(); ++r) {
    const auto& row = pf.rows[r];
    SCOPED_TRACE("per-frame row " + std::to_string(r + 1));
    ASSERT_EQ(row.size(), pf.header.size());
    bool any_known = false, all_valid = true;
    std::string failed;
    for (std::size_t j = 0; j < joints.size(); ++j) {
      const std::size_t cf = pf.column(joints[j] + ".F");
      const std::size_t cv = pf.column(joints[j] + ".valid");
      ASSERT_LT(cf, pf.header.size()) << joints[j];
      ASSERT_LT(cv, pf.header.size()) << joints[j];
      ASSERT_EQ(row[cf].empty(), row[cv].empty()) << joints[j];
      if (row[cf].empty()) {
        ++joint_counts[j].missing;
        continue;
      }
      any_known = true;
      ++joint_counts[j].evaluated;
      ASSERT_TRUE(row[cv] == "0" || row[cv] == "1") << row[cv];
      const double f = std::stod(row[cf]);
      EXPECT_EQ(row[cv] == "1", f >= iso) << joints[j] << ".F = " << row[cf];
      if (row[cv] == "1") {
        ++joint_counts[j].valid;
      } else {
        all_valid = false;
        failed += (failed.empty() ? "" : "|") + joints[j];
      }
    }
    EXPECT_EQ(row[2], failed) << "the failed column names exactly the joints whose valid is 0";
    if (!any_known) {
      EXPECT_EQ(row[1], "");
      continue;
    }
    ++frame_counts.evaluated;
    ASSERT_TRUE(row[1] == "0" || row[1] == "1") << row[1];
    EXPECT_EQ(row[1] == "1", all_valid);
    if (row[1] == "1") ++frame_counts.valid;
  }
  EXPECT_EQ(static_cast<std::int64_t>(pf.rows.size()), summary.at("frames").get<std::int64_t>());
  EXPECT_EQ(frame_counts.evaluated, summary.at("evaluated").get<std::int64_t>());
  EXPECT_EQ(frame_counts.valid, summary.at("valid").get<std::int64_t>());
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const json& js = summary.at("joints").at(joints[j]);
    EXPECT_EQ(joint_counts[j].evaluated, js.at("evaluated").get<std::int64_t>()) << joints[j];
    EXPECT_EQ(joint_counts[j].valid, js.at("valid").get<std::int64_t>()) << joints[j];
    EXPECT_EQ(joint_counts[j].missing, js.at("missing").get<std::int64_t>()) << joints[j];
  }
}

/// The summary's counts are consistent: valid ≤ evaluated ≤ frames, fraction = valid/evaluated.
void expect_consistent(const json& o, const std::string& what) {
  SCOPED_TRACE(what);
  const auto evaluated = o.at("evaluated").get<std::int64_t>();
  const auto valid = o.at("valid").get<std::int64_t>();
  EXPECT_GE(valid, 0);
  EXPECT_LE(valid, evaluated);
  ASSERT_GT(evaluated, 0);
  EXPECT_DOUBLE_EQ(o.at("valid_fraction").get<double>(), static_cast<double>(valid) / static_cast<double>(evaluated));
}

const char* const kHeader = "frame,shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n";

class CliTest : public CliFixture {
 protected:


  /// synth + learn: a model of both joints of the synthetic subject.
  std::string make_model(const std::string& name, const std::string& frames = "20000",
                         std::initializer_list<std::string> extra = {}) {
    const std::string train = path(name + ".train.csv");
    const std::string model = path(name);
    ok({"synth", "-o", train, "--frames", frames, "--seed", "1"});
    std::vector<std::string> args{"learn", train, "-o", model};
    args.insert(args.end(), extra.begin(), extra.end());
    ok(args);
    EXPECT_TRUE(fs::exists(model)) << model;
    return model;
  }

  /// Parses stdout as exactly one JSON object.
  static json parse_object(const Result& r) {
    json j;
    try {
      j = json::parse(r.out);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "stdout is not one JSON document: " << e.what() << "\n" << r.out.substr(0, 2000);
      return json::object();
    }
    EXPECT_TRUE(j.is_object()) << r.out.substr(0, 2000);
    return j;
  }

};

// --- 1. synth → learn → check ----------------------------------------------------------------

TEST_F(CliTest, SynthLearnCheckAcceptsHeldOutAndRejectsOutside) {
  const std::string train = path("train.csv"), test = path("test.csv"), outside = path("out.csv");
  const std::string model = path("model.json");
  ok({"synth", "-o", train, "--frames", "40000", "--seed", "1"});
  ok({"synth", "-o", test, "--frames", "5000", "--seed", "2"});
  ok({"synth", "-o", outside, "--kind", "outside", "--margin", "20", "--frames", "5000", "--seed", "3"});
  for (const auto& f : {train, test, outside}) ASSERT_TRUE(fs::exists(f)) << f;
  EXPECT_EQ(lines_of(slurp(test)).size(), 5001u);  // header + 5000 frames

  ASSERT_FALSE(fs::exists(model));
  ok({"learn", train, "-o", model});
  ASSERT_TRUE(fs::exists(model));
  ASSERT_GT(fs::file_size(model), 0u);
  json model_json;
  EXPECT_NO_THROW(model_json = json::parse(slurp(model))) << "the model file is not JSON";
  EXPECT_TRUE(model_json.is_object());

  // Held-out poses of the same subject.
  const std::string pf = path("pf.csv");
  const Result held = ok({"check", "--model", model, test, "--json", "--per-frame", pf});
  const json h = parse_object(held);
  ASSERT_TRUE(h.contains("frames") && h.contains("evaluated") && h.contains("valid") && h.contains("valid_fraction") &&
              h.contains("joints"))
      << h.dump(2);
  EXPECT_EQ(h.at("frames").get<std::int64_t>(), 5000);
  EXPECT_EQ(h.at("evaluated").get<std::int64_t>(), 5000);
  expect_consistent(h, "held-out: all joints");
  for (const char* j : {"shoulder", "elbow"}) {
    ASSERT_TRUE(h.at("joints").contains(j)) << h.dump(2);
    const json& o = h.at("joints").at(j);
    ASSERT_TRUE(o.contains("evaluated") && o.contains("valid") && o.contains("valid_fraction")) << o.dump(2);
    EXPECT_EQ(o.at("evaluated").get<std::int64_t>(), 5000) << j;
    expect_consistent(o, std::string("held-out: ") + j);
    EXPECT_GE(o.at("valid_fraction").get<double>(), 0.97) << j;
    EXPECT_GE(o.at("valid").get<std::int64_t>(), h.at("valid").get<std::int64_t>()) << j;
  }
  EXPECT_GE(h.at("valid_fraction").get<double>(), 0.97);

  // The per-frame file of the same check: one row per input frame, frames 0..4999 as written
  // by synth, and the rows add up to the JSON totals.
  {
    SCOPED_TRACE("per-frame of test.csv");
    const PerFrame rows = parse_per_frame(slurp(pf));
    ASSERT_EQ(rows.rows.size(), 5000u);
    for (std::size_t i = 0; i < rows.rows.size(); i += 997) EXPECT_EQ(rows.rows[i][0], std::to_string(i));
    EXPECT_EQ(rows.rows.back()[0], "4999");
    expect_per_frame_agrees(rows, h, {"shoulder", "elbow"}, 7.0);  // 7: the default iso
  }

  // Shoulder poses 20° beyond the subject's limits (the elbow stays valid).
  const json o = parse_object(ok({"check", "--model", model, outside, "--json"}));
  EXPECT_EQ(o.at("frames").get<std::int64_t>(), 5000);
  EXPECT_EQ(o.at("evaluated").get<std::int64_t>(), 5000);
  expect_consistent(o, "outside: all joints");
  const json& sh = o.at("joints").at("shoulder");
  expect_consistent(sh, "outside: shoulder");
  EXPECT_EQ(sh.at("evaluated").get<std::int64_t>(), 5000);
  EXPECT_LE(sh.at("valid_fraction").get<double>(), 0.02);
  EXPECT_LE(o.at("valid_fraction").get<double>(), 0.02);
  expect_consistent(o.at("joints").at("elbow"), "outside: elbow");
  // The model couples shoulder -> elbow by default; conditioned on impossible shoulders the
  // elbow is judged by the keyframes nearest to them. Uncoupled, the (valid) elbows all pass.
  const std::string uncoupled = path("uncoupled.json");
  ok({"learn", train, "-o", uncoupled, "--no-couple"});
  const json u = parse_object(ok({"check", "--model", uncoupled, outside, "--json"}));
  EXPECT_GE(u.at("joints").at("elbow").at("valid_fraction").get<double>(), 0.97);
  EXPECT_LE(u.at("joints").at("shoulder").at("valid_fraction").get<double>(), 0.02);
}

// --- 2. --per-frame ----------------------------------------------------------------------------

TEST_F(CliTest, PerFrameEchoesFrameColumnAndAgreesWithJson) {
  const std::string model = make_model("model.json");
  // By hand: frame numbers neither increasing nor starting at 0, a time column (not echoed), a
  // frame with the shoulder unknown, and an elbow flexed 172° (its limit is 145°).
  const std::string table = path("hand.csv");
  spit(table,
       "frame,time,shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n"
       "10,0,1,0,0,0,0.5,0.1\n"
       "20,0.1,0.7071067811865476,0.7071067811865476,0,0,0.5,0\n"
       "30,0.2,0,0,0,1,3.0,0\n"
       "-7,0.3,,,,,0.5,0.1\n");
  const std::string pf = path("pf.csv");
  const Result r = ok({"check", "--model", model, table, "--json", "--per-frame", pf});
  const json summary = parse_object(r);
  ASSERT_TRUE(fs::exists(pf));
  const std::string text = slurp(pf);
  const std::vector<std::string> lines = lines_of(text);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines[0], "frame,valid,failed,shoulder.F,shoulder.valid,elbow.F,elbow.valid");
  const PerFrame rows = parse_per_frame(text);
  ASSERT_EQ(rows.rows.size(), 4u) << text;
  const std::vector<std::string> frames{"10", "20", "30", "-7"};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(rows.rows[i][0], frames[i]) << "row " << i + 1;

  // Frame 30: the elbow is far outside, so the frame is invalid.
  EXPECT_EQ(rows.rows[2][6], "0") << text;
  EXPECT_EQ(rows.rows[2][1], "0") << text;
  EXPECT_EQ(rows.rows[2][2], "elbow") << text;  // the failed column names the joint
  // Frame -7: shoulder unknown → empty shoulder cells; the frame is still evaluated (elbow).
  EXPECT_EQ(rows.rows[3][3], "");
  EXPECT_EQ(rows.rows[3][4], "");
  EXPECT_NE(rows.rows[3][5], "");
  EXPECT_NE(rows.rows[3][1], "");

  EXPECT_EQ(summary.at("frames").get<std::int64_t>(), 4);
  EXPECT_EQ(summary.at("evaluated").get<std::int64_t>(), 4);
  EXPECT_EQ(summary.at("joints").at("shoulder").at("missing").get<std::int64_t>(), 1);
  EXPECT_EQ(summary.at("joints").at("shoulder").at("evaluated").get<std::int64_t>(), 3);
  EXPECT_EQ(summary.at("joints").at("elbow").at("missing").get<std::int64_t>(), 0);
  EXPECT_EQ(summary.at("joints").at("elbow").at("evaluated").get<std::int64_t>(), 4);
  expect_consistent(summary, "all joints");
  expect_per_frame_agrees(rows, summary, {"shoulder", "elbow"}, 7.0);

  // '-' writes the same CSV to stdout (and nothing else there without --json).
  const Result to_stdout = ok({"check", "--model", model, table, "--per-frame", "-"});
  EXPECT_EQ(to_stdout.out, text);
}

TEST_F(CliTest, PerFrameWithoutFrameColumnNumbersRowsFromZero) {
  const std::string model = make_model("model.json");
  const std::string table = path("noframe.csv");
  spit(table,
       "shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n"
       "1,0,0,0,0.5,0.1\n"
       ",,,,0.6,0\n"
       "0.7071067811865476,0.7071067811865476,0,0,0.5,0\n");
  const std::string pf = path("pf.csv");
  const json summary = parse_object(ok({"check", "--model", model, table, "--json", "--per-frame", pf}));
  const std::string text = slurp(pf);
  const PerFrame rows = parse_per_frame(text);
  EXPECT_EQ(lines_of(text).at(0), "frame,valid,failed,shoulder.F,shoulder.valid,elbow.F,elbow.valid");
  ASSERT_EQ(rows.rows.size(), 3u) << text;
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(rows.rows[i][0], std::to_string(i)) << text;
  EXPECT_EQ(rows.rows[1][3], "");
  EXPECT_EQ(rows.rows[1][4], "");
  EXPECT_EQ(summary.at("joints").at("shoulder").at("missing").get<std::int64_t>(), 1);
  expect_per_frame_agrees(rows, summary, {"shoulder", "elbow"}, 7.0);
}

// --- 3. errors -----------------------------------------------------------------------------------

TEST_F(CliTest, LearnBadCellFailsWithOneLineAndWritesNothing) {
  const std::string bad = path("bad.csv");
  std::string text = kHeader;                // line 1
  text += "0,1,0,0,0,0.5,0.1\n";             // line 2
  text += "1,1,0,0,0,0.5,0.1\n";             // line 3
  text += "2,1,abc,0,0,0.5,0.1\n";           // line 4: bad cell
  text += "3,1,0,0,0,0.5,0.1\n";             // line 5
  spit(bad, text);

  // No model yet: none is created.
  const std::string model = path("model.json");
  const Result r = run({"learn", bad, "-o", model});
  EXPECT_NE(r.code, 0) << describe(r);
  EXPECT_FALSE(fs::exists(model));
  ASSERT_FALSE(r.err.empty()) << describe(r);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "stderr must be one line:\n" << r.err;
  EXPECT_EQ(r.err.back(), '\n');
  EXPECT_TRUE(contains(r.err, bad + ":4:")) << r.err;

  // An existing model is left as it was, byte for byte, and no temporary file remains.
  const std::string before = "{\"previous\": \"model\", \"bytes\": [1, 2, 3]}\n";
  spit(model, before);
  const Result again = run({"learn", bad, "-o", model});
  EXPECT_NE(again.code, 0) << describe(again);
  EXPECT_TRUE(contains(again.err, bad + ":4:")) << again.err;
  EXPECT_EQ(slurp(model), before);
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_FALSE(contains(e.path().filename().string(), ".tmp")) << "left behind: " << e.path();
  }
}

TEST_F(CliTest, CheckCorruptModelFailsNamingTheModelAndWritesNoPerFrame) {
  const std::string table = path("poses.csv");
  spit(table, std::string(kHeader) + "0,1,0,0,0,0.5,0.1\n1,1,0,0,0,0.6,0.1\n");
  const std::string pf = path("pf.csv");
  int k = 0;
  for (const std::string& content : {std::string("{not json"), std::string("{}"), std::string(""),
                                    std::string("{\"format\": \"jointlimits-model\", \"version\": 1, \"joints\": [")}) {
    SCOPED_TRACE("model content: '" + content + "'");
    const std::string model = path("corrupt" + std::to_string(++k) + ".json");
    spit(model, content);
    const Result r = run({"check", "--model", model, table, "--json", "--per-frame", pf});
    EXPECT_NE(r.code, 0) << describe(r);
    EXPECT_TRUE(contains(r.err, model)) << describe(r);
    EXPECT_FALSE(fs::exists(pf)) << "--per-frame written although check failed";
    const Result ins = run({"inspect", model});
    EXPECT_NE(ins.code, 0) << describe(ins);
    EXPECT_TRUE(contains(ins.err, model)) << describe(ins);
  }
}

TEST_F(CliTest, CheckFailureOnASecondInputWritesNoPerFrame) {
  const std::string model = make_model("model.json", "5000", {"--joint", "elbow"});
  const std::string good = path("good.csv"), bad = path("bad.csv");
  spit(good, "frame,elbow.a1,elbow.a2\n0,0.5,0.1\n1,0.6,0\n");
  spit(bad, "frame,elbow.a1,elbow.a2\n0,0.5,0.1\n1,0.6,nan\n");
  const std::string pf = path("pf.csv");
  const Result r = run({"check", "--model", model, good, bad, "--per-frame", pf, "--json"});
  EXPECT_NE(r.code, 0) << describe(r);
  EXPECT_TRUE(contains(r.err, bad + ":3:")) << describe(r);
  EXPECT_FALSE(fs::exists(pf));
  // An existing per-frame file is left as it was.
  spit(pf, "old\n");
  const Result again = run({"check", "--model", model, good, bad, "--per-frame", pf});
  EXPECT_NE(again.code, 0) << describe(again);
  EXPECT_EQ(slurp(pf), "old\n");
  // Both good: two inputs give an input column.
  ok({"check", "--model", model, good, good, "--per-frame", pf});
  EXPECT_EQ(lines_of(slurp(pf)).at(0), "input,frame,valid,failed,elbow.F,elbow.valid");
}

TEST_F(CliTest, NonexistentInputsFail) {
  const std::string model = make_model("model.json", "5000", {"--joint", "elbow"});
  const std::string table = path("poses.csv");
  spit(table, "frame,elbow.a1,elbow.a2\n0,0.5,0.1\n");
  const std::string missing = path("missing.csv");
  const std::string out = path("new-model.json");
  const std::string pf = path("pf.csv");
  const std::vector<std::vector<std::string>> commands{
      {"learn", missing, "-o", out},
      {"learn", table, missing, "-o", out},
      {"check", "--model", model, missing, "--per-frame", pf},
      {"check", "--model", path("missing-model.json"), table, "--per-frame", pf},
      {"inspect", path("missing-model.json")},
  };
  for (const auto& args : commands) {
    const Result r = run(args);
    EXPECT_NE(r.code, 0) << describe(r);
    EXPECT_FALSE(r.err.empty()) << describe(r);
    EXPECT_TRUE(r.out.empty()) << describe(r);
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(pf));
}

TEST_F(CliTest, UnknownSubcommandOrOptionFails) {
  const std::string table = path("poses.csv");
  spit(table, std::string(kHeader) + "0,1,0,0,0,0.5,0.1\n");
  const std::vector<std::vector<std::string>> commands{
      {},                                                // no subcommand
      {"bogus"},                                         // unknown subcommand
      {"--bogus", "inspect", "x"},                       // unknown global option
      {"learn", "--bogus", table, "-o", path("m.json")},  // unknown option of a subcommand
      {"check", "--model"},                              // option without its value
      {"synth", "-o", path("s.csv"), "--kind", "sideways"},
      {"synth", "-o", path("s.csv"), "--frames", "0"},
      {"demo", "--frames", "ten"},
  };
  for (const auto& args : commands) {
    const Result r = run(args);
    EXPECT_NE(r.code, 0) << describe(r);
  }
  EXPECT_FALSE(fs::exists(path("m.json")));
  EXPECT_FALSE(fs::exists(path("s.csv")));
}

// --- 4. inspect ----------------------------------------------------------------------------------

TEST_F(CliTest, InspectListsJointsKindsAndPrimitives) {
  const std::string model = make_model("model.json");
  const json j = parse_object(ok({"inspect", model, "--json"}));
  ASSERT_TRUE(j.contains("joints") && j.at("joints").is_array()) << j.dump(2);
  ASSERT_EQ(j.at("joints").size(), 2u) << j.dump(2);
  const json* shoulder = nullptr;
  const json* elbow = nullptr;
  for (const json& o : j.at("joints")) {
    if (o.at("name") == "shoulder") shoulder = &o;
    if (o.at("name") == "elbow") elbow = &o;
  }
  ASSERT_NE(shoulder, nullptr) << j.dump(2);
  ASSERT_NE(elbow, nullptr) << j.dump(2);
  EXPECT_EQ(shoulder->at("dof").get<int>(), 3);
  EXPECT_EQ(shoulder->at("kind").get<std::string>(), "quaternion_field");
  EXPECT_FALSE(shoulder->contains("sequence"));
  EXPECT_GT(shoulder->at("field").at("primitives").get<std::int64_t>(), 0);
  EXPECT_EQ(elbow->at("dof").get<int>(), 2);
  EXPECT_EQ(elbow->at("kind").get<std::string>(), "euler_field");
  EXPECT_EQ(elbow->at("sequence").get<std::string>(), "zy");
  EXPECT_GT(elbow->at("field").at("primitives").get<std::int64_t>(), 0);
  EXPECT_EQ(shoulder->at("learned_from_samples").get<std::int64_t>(), 20000);

  const Result text = ok({"inspect", model});
  EXPECT_TRUE(contains(text.out, "shoulder")) << text.out;
  EXPECT_TRUE(contains(text.out, "elbow")) << text.out;
  EXPECT_TRUE(contains(text.out, "quaternion_field")) << text.out;
  EXPECT_TRUE(contains(text.out, "sequence zy")) << text.out;
}

// --- 5. --help -----------------------------------------------------------------------------------

TEST_F(CliTest, HelpForProgramAndEverySubcommand) {
  const Result main_help = ok({"--help"});
  EXPECT_TRUE(contains(main_help.out, "Usage")) << describe(main_help);
  for (const char* sub : {"demo", "learn", "check", "inspect", "synth"}) {
    EXPECT_TRUE(contains(main_help.out, sub)) << "main --help does not list " << sub;
    for (const char* flag : {"--help", "-h"}) {
      const Result r = ok({sub, flag});
      EXPECT_TRUE(contains(r.out, "Usage")) << describe(r);
      EXPECT_TRUE(contains(r.out, sub)) << describe(r);
    }
  }
  const Result version = ok({"--version"});
  EXPECT_TRUE(contains(version.out, "0.1")) << describe(version);
}

// --- 6. demo -------------------------------------------------------------------------------------

TEST_F(CliTest, DemoJsonReportsAccuracy) {
  const Result r = ok({"demo", "--frames", "30000", "--held-out", "2000", "--probes", "5000", "--outside-probes",
                       "1000", "--json"});
  const json j = parse_object(r);
  ASSERT_TRUE(j.contains("accuracy")) << j.dump(2);
  const json& acc = j.at("accuracy");
  EXPECT_GE(acc.at("shoulder").at("held_out_accepted").get<double>(), 0.97);
  EXPECT_GE(acc.at("shoulder").at("outside_rejected_by_margin_deg").at("20").get<double>(), 0.95);
  EXPECT_GE(acc.at("elbow").at("held_out_accepted").get<double>(), 0.97);
  EXPECT_EQ(j.at("training_frames").get<std::int64_t>(), 30000);
}

// --- 7. --sequence -------------------------------------------------------------------------------

TEST_F(CliTest, LearnSequenceOptionIsValidatedAndRecorded) {
  const std::string train = path("train.csv");
  ok({"synth", "-o", train, "--frames", "20000", "--seed", "4"});
  const std::string model = path("model.json");
  const Result wrong = run({"learn", train, "-o", model, "--sequence", "elbow=zyx"});
  EXPECT_NE(wrong.code, 0) << describe(wrong);
  EXPECT_TRUE(contains(wrong.err, "elbow")) << describe(wrong);
  EXPECT_FALSE(fs::exists(model));
  const Result malformed = run({"learn", train, "-o", model, "--sequence", "elbow"});
  EXPECT_NE(malformed.code, 0) << describe(malformed);
  EXPECT_FALSE(fs::exists(model));

  ok({"learn", train, "-o", model, "--sequence", "elbow=xy"});
  const json j = parse_object(ok({"inspect", model, "--json"}));
  bool found = false;
  for (const json& o : j.at("joints")) {
    if (o.at("name") != "elbow") continue;
    found = true;
    EXPECT_EQ(o.at("sequence").get<std::string>(), "xy");
    EXPECT_EQ(o.at("kind").get<std::string>(), "euler_field");
  }
  EXPECT_TRUE(found) << j.dump(2);
}

// --- 8. --quiet ----------------------------------------------------------------------------------

TEST_F(CliTest, QuietLearnPrintsNothingOnStdout) {
  const std::string train = path("train.csv");
  ok({"synth", "-o", train, "--frames", "20000", "--seed", "1"});
  // Without --quiet, learn reports on stdout.
  const Result loud = ok({"learn", train, "-o", path("loud.json")});
  EXPECT_FALSE(loud.out.empty());

  // As a global option before the subcommand.
  const Result global = ok({"--quiet", "learn", train, "-o", path("global.json")});
  EXPECT_EQ(global.out, "");
  EXPECT_TRUE(fs::exists(path("global.json")));

  // After the subcommand, as in `learn ... --quiet`.
  // CLI BUG (apps/jointlimits/main.cpp): -q/--quiet is an option of the main app only, and
  // CLI11 subcommands do not fall through to their parent, so `learn ... --quiet` exits 109
  // ("The following argument was not expected: --quiet"). Fix: app.fallthrough() before the
  // subcommands are registered (or add the flag to every subcommand).
  const Result quiet = run({"learn", train, "-o", path("quiet.json"), "--quiet"});
  EXPECT_EQ(quiet.code, 0) << describe(quiet);
  EXPECT_EQ(quiet.out, "");
  EXPECT_TRUE(fs::exists(path("quiet.json")));
}

}  // namespace

// --- hierarchy: couplings, evaluate, keyframe ranges --------------------------------------------

TEST_F(CliTest, LearnCouplesShoulderAndElbowByDefaultAndOnRequest) {
  const std::string train = path("train.csv");
  ok({"synth", "-o", train, "--frames", "20000", "--seed", "1"});
  const std::string coupled = path("coupled.json"), plain = path("plain.json"), reversed = path("reversed.json");
  const json report = parse_object(ok({"learn", train, "-o", coupled, "--json"}));
  ASSERT_EQ(report.at("couplings").size(), 1u) << report.dump();
  EXPECT_EQ(report["couplings"][0]["parent"], "shoulder");
  EXPECT_EQ(report["couplings"][0]["child"], "elbow");
  EXPECT_EQ(report["couplings"][0]["paired_frames"].get<std::int64_t>(), 20000);
  EXPECT_GT(report["couplings"][0]["own"].get<std::int64_t>(), 0);
  const json file = json::parse(slurp(coupled));
  EXPECT_EQ(file.at("version").get<int>(), 2);
  ASSERT_EQ(file.at("couplings").size(), 1u);

  ok({"learn", train, "-o", plain, "--no-couple"});
  EXPECT_FALSE(json::parse(slurp(plain)).contains("couplings"));
  // Any pair: the 3-DOF shoulder conditioned on the 2-DOF elbow.
  const json rev = parse_object(ok({"learn", train, "-o", reversed, "--couple", "elbow:shoulder", "--json"}));
  ASSERT_EQ(rev.at("couplings").size(), 1u);
  EXPECT_EQ(rev["couplings"][0]["parent"], "elbow");
  const json checked = parse_object(ok({"check", "--model", reversed, train, "--json"}));
  EXPECT_EQ(checked["joints"]["shoulder"]["conditioned_on"], "elbow");
  EXPECT_GE(checked.at("valid_fraction").get<double>(), 0.9);

  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"--couple", "shoulder"}, {"--couple", "hip:elbow"}, {"--couple", "shoulder:elbow", "--no-couple"},
           {"--margin", "-3"}, {"--margin", "lots"}, {"--margin", "auto", "--group-by", "("},
           {"--margin", "10", "--margin-outward", "1.5"}, {"--margin", "10", "--margin-outward", "nan"},
           {"--margin", "10", "--margin-outward", "auto"},
           {"--margin", "auto", "--margin-outward", "auto", "--outward-candidates", "0,2"}}) {
    std::vector<std::string> args{"learn", train, "-o", path("bad.json")};
    args.insert(args.end(), bad.begin(), bad.end());
    const Result r = run(args);
    EXPECT_NE(r.code, 0) << describe(r);
    EXPECT_FALSE(fs::exists(path("bad.json")));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST_F(CliTest, CheckNamesTheJointThatFailsUnderTheCoupling) {
  const std::string coupled = make_model("coupled.json", "40000");
  const std::string plain = make_model("plain.json", "40000", {"--no-couple"});
  // Humerus internally rotated 70° at 20° elevation in the sagittal plane: the forearm meets the
  // chest beyond ~85° of flexion (docs/synthetic-subject.md); 130° is possible only elsewhere.
  const std::string table = path("chest.csv");
  spit(table,
       "frame,shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n"
       "0,0.8054,0.1411,0.5595,-0.1379,2.2689,0\n"
       "1,0.8054,0.1411,0.5595,-0.1379,0.7854,0.17\n");
  const Result c = ok({"check", "--model", coupled, table, "--per-frame", "-", "--quiet"});
  const Result p = ok({"check", "--model", plain, table, "--per-frame", "-", "--quiet"});
  const auto rc = lines_of(c.out), rp = lines_of(p.out);
  ASSERT_EQ(rc.size(), 3u) << c.out;
  ASSERT_EQ(rp.size(), 3u) << p.out;
  EXPECT_EQ(split(rc[1], ',').at(2), "elbow") << c.out;
  EXPECT_EQ(split(rc[2], ',').at(2), "") << c.out;
  EXPECT_EQ(split(rp[1], ',').at(2), "") << p.out;
}

TEST_F(CliTest, InspectKeyframesShowsTheElbowRangeVaryingWithTheShoulder) {
  const std::string model = make_model("model.json", "60000");
  const json j = parse_object(ok({"inspect", model, "--keyframes", "--step", "2", "--json"}));
  ASSERT_EQ(j.at("couplings").size(), 1u);
  const json& c = j["couplings"][0];
  ASSERT_GT(c.at("ranges").size(), 10u);
  // The synthetic subject loses up to 60° of flexion with the humerus rotated in at low
  // elevation: some keyframes must allow clearly less than the full 145°.
  EXPECT_LT(c["a1_upper_deg"]["min"].get<double>(), 135.0);
  EXPECT_GT(c["a1_upper_deg"]["max"].get<double>(), 140.0);
  for (const auto& r : c["ranges"]) ASSERT_TRUE(r.contains("parent_deg") && r.contains("range_deg")) << r.dump();
  const Result text = ok({"inspect", model, "--keyframes"});
  EXPECT_TRUE(contains(text.out, "upper bound of a1 across keyframes")) << text.out;
}

TEST_F(CliTest, EvaluateSyntheticScoresEveryLimitAgainstTheTruth) {
  const json j = parse_object(ok({"evaluate", "--synthetic", "--frames", "30000", "--uniform-probes", "5000",
                                  "--extreme-probes", "1000", "--near-probes", "1000", "--recombined-probes", "2000",
                                  "--json"}));
  ASSERT_TRUE(j.contains("limits")) << j.dump();
  std::map<std::string, json> rows;
  for (const auto& r : j["limits"]) rows[r["name"].get<std::string>()] = r;
  for (const char* name : {"hierarchical", "implicit, uncoupled", "euler-box", "swing-twist-cone"}) {
    ASSERT_TRUE(rows.count(name)) << name << " missing in " << j.dump();
    ASSERT_TRUE(rows[name].contains("ground_truth")) << name;
    EXPECT_EQ(rows[name]["held_out"].get<std::int64_t>(), 3000) << name;
  }
  const auto recombined = [&](const char* name) { return rows[name]["probes"]["recombined"]["truly_invalid_rejected"].get<double>(); };
  EXPECT_GT(recombined("hierarchical"), recombined("implicit, uncoupled") + 0.1);
  EXPECT_GT(rows["hierarchical"]["ground_truth"]["iou"].get<double>(), rows["swing-twist-cone"]["ground_truth"]["iou"].get<double>());
  EXPECT_GT(rows["swing-twist-cone"]["ground_truth"]["iou"].get<double>(), rows["euler-box"]["ground_truth"]["iou"].get<double>());
  EXPECT_EQ(rows["euler-box"]["probes"]["extreme 3°"]["rejected"].get<double>(), 1.0);

  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"evaluate"}, {"evaluate", "--synthetic", "--train", path("x.csv")}, {"evaluate", "--synthetic", "--frames", "10"}}) {
    spit(path("x.csv"), "frame,elbow.a1,elbow.a2\n0,0.1,0.2\n");
    const Result r = run(bad);
    EXPECT_NE(r.code, 0) << describe(r);
  }
}

TEST_F(CliTest, LearnMarginAutoCrossValidatesOverGroups) {
  const std::string a = path("subject_a.csv"), b = path("subject_b.csv"), model = path("m.json");
  ok({"synth", "-o", a, "--frames", "6000", "--seed", "1"});
  ok({"synth", "-o", b, "--frames", "6000", "--seed", "2"});
  const json j = parse_object(ok({"learn", a, b, "-o", model, "--margin", "auto", "--margin-candidates", "0,3",
                                  "--target-acceptance", "0.5", "--group-by", "subject_[ab]", "--json"}));
  ASSERT_TRUE(j.contains("margin_selection")) << j.dump();
  const json& s = j["margin_selection"];
  EXPECT_EQ(s["groups"].get<int>(), 2);
  ASSERT_EQ(s["curve"].size(), 2u);
  EXPECT_EQ(s["curve"][0]["cv_frames"].get<std::int64_t>(), 12000);
  EXPECT_LE(s["curve"][0]["cv_accepted"].get<double>(), s["curve"][1]["cv_accepted"].get<double>() + 0.002);
  EXPECT_EQ(j["margin_deg"].get<double>(), 0.0) << "0° already reaches 0.5 on the same subject";
  EXPECT_EQ(j["margin_outward"].get<double>(), 1.0);
  // The outward fraction too: the smallest candidate already reaches the target.
  const json o = parse_object(ok({"learn", a, b, "-o", model, "--margin", "auto", "--margin-candidates", "0,3",
                                  "--target-acceptance", "0.5", "--group-by", "subject_[ab]", "--margin-outward", "auto",
                                  "--outward-candidates", "1,0", "--json"}));
  EXPECT_EQ(o["margin_outward"].get<double>(), 0.0) << o.dump();
  ASSERT_EQ(o["margin_selection"]["curve"].size(), 2u);
  EXPECT_EQ(o["margin_selection"]["curve"][1]["margin_outward"].get<double>(), 0.0);
  // One group only: cross-validation is impossible.
  const Result r = run({"learn", a, "-o", path("one.json"), "--margin", "auto"});
  EXPECT_NE(r.code, 0) << describe(r);
  EXPECT_TRUE(contains(r.err, "two groups")) << r.err;
}

TEST_F(CliTest, SideMovingPicksTheLeftArmOfTheLeftArmedRecording) {
  // UI-PRMD subject 7 abducts the left arm in m07 (docs/evaluation.md).
  const auto file = jointlimits::testing::data_file("trc/ui-prmd/m07_s07_e01.trc");
  if (!file) GTEST_SKIP() << "shared data not available";
  const json j = parse_object(ok({"learn", *file, "-o", path("m.json"), "--side", "moving", "--json", "--no-couple"}));
  const std::string dump = j.dump();
  EXPECT_TRUE(contains(dump, "\"side\":\"left\"")) << dump.substr(0, 2000);
  EXPECT_FALSE(contains(dump, "\"side\":\"right\"")) << dump.substr(0, 2000);
}

// --- project -----------------------------------------------------------------------------------

TEST_F(CliTest, ProjectMakesEveryFrameValidKeepsValidOnesAndReportsTheMoves) {
  const std::string model = make_model("model.json", "40000");
  const std::string outside = path("outside.csv");
  ok({"synth", "-o", outside, "--kind", "outside", "--margin", "20", "--frames", "300", "--seed", "3"});
  // Frame numbers of our own, a valid frame first (a held-out pose of the subject) and the
  // impossible chest pose of CheckNamesTheJointThatFailsUnderTheCoupling.
  const std::string valid = path("valid.csv");
  ok({"synth", "-o", valid, "--frames", "1", "--seed", "9"});
  const auto vrows = lines_of(slurp(valid));
  ASSERT_EQ(vrows.size(), 2u);
  const std::string valid_cells = vrows[1].substr(vrows[1].find(',') + 1);
  const std::string table = path("in.csv");
  std::string text = "frame,shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n";
  text += "100," + valid_cells + "\n";
  text += "101,0.8054,0.1411,0.5595,-0.1379,2.2689,0\n";
  const auto orows = lines_of(slurp(outside));
  for (std::size_t i = 1; i < orows.size(); ++i) text += std::to_string(101 + i) + orows[i].substr(orows[i].find(',')) + "\n";
  spit(table, text);
  const bool was_valid = parse_object(ok({"check", "--model", model, table, "--json"})).at("valid").get<std::int64_t>() >= 1;
  ASSERT_TRUE(was_valid);

  const std::string out = path("out.csv");
  const json j = parse_object(ok({"project", "--model", model, table, "-o", out, "--json"}));
  EXPECT_EQ(j.at("frames").get<std::int64_t>(), 302);
  EXPECT_GE(j.at("invalid").get<std::int64_t>(), 290);
  EXPECT_EQ(j.at("made_valid").get<std::int64_t>(), j.at("invalid").get<std::int64_t>());
  EXPECT_GT(j.at("pulled_back").get<std::int64_t>(), 0);  // near the boundary, slides end just outside
  ASSERT_TRUE(fs::exists(out));
  ASSERT_TRUE(fs::exists(path("out.moved.csv")));
  // Same columns and frame numbers; the valid frame's cells unchanged.
  const auto in_rows = lines_of(slurp(table)), out_rows = lines_of(slurp(out));
  ASSERT_EQ(out_rows.size(), in_rows.size());
  EXPECT_EQ(out_rows[0], in_rows[0]);
  for (std::size_t i = 1; i < out_rows.size(); ++i) EXPECT_EQ(split(out_rows[i], ',')[0], split(in_rows[i], ',')[0]) << i;
  EXPECT_EQ(out_rows[1], in_rows[1]);
  // Every output frame is valid under the model.
  const json c = parse_object(ok({"check", "--model", model, out, "--json"}));
  EXPECT_EQ(c.at("valid").get<std::int64_t>(), 302);
  // The moves: 0 for the valid frame, > 0 for the chest pose's elbow, in degrees.
  const auto moved = lines_of(slurp(path("out.moved.csv")));
  ASSERT_EQ(moved.size(), 303u);
  EXPECT_EQ(moved[0], "frame,was_valid,valid,seeded,refined,outcome,iterations,shoulder.moved_deg,elbow.moved_deg");
  const auto first = split(moved[1], ','), chest = split(moved[2], ',');
  EXPECT_EQ(first[0], "100");
  EXPECT_EQ(first[1], "1");
  EXPECT_EQ(first[7], "0");
  EXPECT_EQ(first[8], "0");
  EXPECT_EQ(chest[0], "101");
  EXPECT_EQ(chest[1], "0");
  EXPECT_EQ(chest[2], "1");
  EXPECT_GT(std::stod(chest[7]) + std::stod(chest[8]), 0.0);
  EXPECT_LT(std::stod(chest[8]), 90.0);
  // The threads used: one per 64 frames, at most the hardware's (302 frames: up to 4). One
  // thread, or more than the hardware has, gives the same files, byte for byte.
  const unsigned hw = std::max(1U, std::thread::hardware_concurrency());
  EXPECT_EQ(j.at("threads").get<unsigned>(), std::min(hw, 4U));
  for (const char* threads : {"1", "64"}) {
    const std::string other = path(std::string("threads") + threads + ".csv");
    const json jt = parse_object(ok({"project", "--model", model, table, "-o", other, "--json", "--threads", threads}));
    EXPECT_EQ(jt.at("threads").get<unsigned>(), std::string(threads) == "1" ? 1U : std::min(hw, 4U));
    EXPECT_EQ(slurp(other), slurp(out)) << threads;
    EXPECT_EQ(slurp(path(std::string("threads") + threads + ".moved.csv")), slurp(path("out.moved.csv"))) << threads;
  }
}

// The CLI's defaults are the library's (ProjectionParams), so that its figures and the
// benchmarks' (which use the library's) describe the same projection.
TEST_F(CliTest, ProjectDefaultsAreTheLibrarys) {
  const Result r = ok({"project", "--help"});
  const jointlimits::solver::ProjectionParams d;
  const std::vector<std::pair<std::string, int>> flags = {
      {"--max-iterations", d.solver.max_iterations}, {"--seeds", d.seed_candidates}, {"--max-halvings", d.max_halvings}};
  const auto rows = lines_of(r.out);
  for (const auto& [flag, value] : flags) {
    const auto row = std::find_if(rows.begin(), rows.end(), [&](const std::string& l) { return contains(l, flag); });
    ASSERT_NE(row, rows.end()) << flag << "\n" << describe(r);
    std::string shown = "=";  // CLI11 prints a captured default as "=VALUE"
    shown += std::to_string(value);
    EXPECT_TRUE(row->ends_with(shown)) << flag << ": " << *row;
  }
}

TEST_F(CliTest, ProjectBadInputFailsAndWritesNothing) {
  const std::string model = make_model("model.json", "20000");
  const std::string bad = path("bad.csv"), out = path("out.csv");
  spit(bad, "frame,shoulder.qw,shoulder.qx,shoulder.qy,shoulder.qz,elbow.a1,elbow.a2\n0,1,0,0,0,0.5,0\n1,1,0,0,x,0.5,0\n");
  const Result r = run({"project", "--model", model, bad, "-o", out});
  EXPECT_NE(r.code, 0) << describe(r);
  EXPECT_TRUE(contains(r.err, "bad.csv")) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(path("out.moved.csv")));
  // A model file that is not a model.
  spit(path("notmodel.json"), "{}");
  const Result m = run({"project", "--model", path("notmodel.json"), bad, "-o", out});
  EXPECT_NE(m.code, 0);
  EXPECT_FALSE(fs::exists(out));
  // A thread count that is not one.
  for (const char* threads : {"-1", "x", "2000"}) {
    const Result t = run({"project", "--model", model, bad, "-o", out, "--threads", threads});
    EXPECT_NE(t.code, 0) << threads;
    EXPECT_TRUE(contains(t.err, "threads")) << t.err;
    EXPECT_FALSE(fs::exists(out));
  }
}

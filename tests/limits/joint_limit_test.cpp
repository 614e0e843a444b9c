// Tests of joint limits, learning from pose tables, checking, and the model file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "jointlimits/core/error.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/limits/model_io.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/synthetic/arm.hpp"
#include "jointlimits/testing/numerical.hpp"

namespace jl = jointlimits;
namespace fs = std::filesystem;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A model learned once from the synthetic subject, plus a 1-DOF joint.
const jl::limits::JointLimitModel& arm_model() {
  static const jl::limits::JointLimitModel model = [] {
    const jl::synthetic::SyntheticArm arm;
    jl::io::PoseTable t = arm.sweep(60000, 1);
    jl::io::PoseColumn wrist{"wrist", 1, Eigen::MatrixXd(1, static_cast<Eigen::Index>(t.frames())), 0};
    std::mt19937_64 rng(3);
    for (Eigen::Index f = 0; f < wrist.values.cols(); ++f) wrist.values(0, f) = jl::testing::uniform(rng, -0.5, 0.8);
    wrist.values(0, 7) = std::nan("");
    wrist.missing = 1;
    t.joints.push_back(wrist);
    return jl::limits::learn_model({t});
  }();
  return model;
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("jl_limits_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter()++));
    fs::create_directories(path);
  }
  ~TempDir() { std::error_code ec; fs::remove_all(path, ec); }
  static int& counter() { static int c = 0; return c; }
};

std::string error_of(const std::string& text) {
  try {
    (void)jl::limits::model_from_json(text, "m.json");
  } catch (const jl::DataError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(JointLimit, QuaternionFieldIsSignInvariantAndHasTheTangentGradient) {
  const auto& shoulder = arm_model().at("shoulder");
  ASSERT_EQ(shoulder.dof(), 3);
  std::mt19937_64 rng(9);
  const jl::synthetic::SyntheticArm arm;
  int checked = 0;
  for (int i = 0; i < 400; ++i) {
    // Poses near the boundary, where the gradient is non-zero.
    const Eigen::Quaterniond q = i % 2 ? arm.sample_valid(rng).shoulder : arm.sample_shoulder_outside(rng, 3 * kDeg);
    const auto a = shoulder.evaluate(q);
    const auto b = shoulder.evaluate(Eigen::Quaterniond(-q.coeffs()));
    ASSERT_EQ(a.value, b.value);
    ASSERT_EQ(a.gradient, b.gradient);
    if (a.value == 0.0) continue;
    auto f = [&](const Eigen::Quaterniond& x) { return shoulder.evaluate(x).value; };
    const Eigen::Vector3d fd = jl::testing::numerical_tangent_gradient(f, q, 1e-7);
    ASSERT_LT((fd - a.gradient).norm(), 2e-3 * (1.0 + a.gradient.norm())) << "fd " << fd.transpose() << " analytic " << a.gradient.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

// A pose's field point is the embedding of its rotation, bit for bit, also for rotations off
// unit length by rounding (a search's interpolated poses): one normalisation, not two (a
// quaternion normalised twice can differ in its last bits). Learning, checks and the
// coupling's lattice all read points this way.
TEST(JointPose, PointIsTheEmbeddingOfItsRotationBitForBit) {
  std::mt19937_64 rng(31);
  int off_unit = 0;
  for (int i = 0; i < 2000; ++i) {
    Eigen::Quaterniond q = jl::testing::random_rotation(rng).slerp(0.37, jl::testing::random_rotation(rng));
    if (i % 2) q.coeffs() *= 1.0 + 1e-9 * static_cast<double>(i % 7);  // visibly off unit length
    off_unit += q.norm() != 1.0 ? 1 : 0;
    const jl::limits::JointPose p = jl::limits::JointPose::of_rotation(q);
    const Eigen::Vector3d e = jl::rotation::embed(q);
    EXPECT_EQ(p.point(), e) << i;
    const jl::limits::JointPose minus = jl::limits::JointPose::of_rotation(Eigen::Quaterniond(-q.coeffs()));
    EXPECT_EQ(minus.point(), jl::rotation::embed(Eigen::Quaterniond(-q.coeffs()))) << i;
  }
  EXPECT_GT(off_unit, 1000);
  EXPECT_EQ(jl::limits::JointPose::of_angles(0.5, -2.0).point(), Eigen::Vector3d(0.5, -2.0, 0.0));
}

TEST(JointLimit, HostileQuaternions) {
  const auto& shoulder = arm_model().at("shoulder");
  EXPECT_TRUE(shoulder.evaluate(Eigen::Quaterniond::Identity()).valid);  // neutral pose
  EXPECT_TRUE(shoulder.evaluate(Eigen::Quaterniond(-1, 0, 0, 0)).valid);
  EXPECT_NO_THROW((void)shoulder.evaluate(Eigen::Quaterniond(1e-12, 1, 0, 0)));
  EXPECT_EQ(shoulder.evaluate(Eigen::Quaterniond(0, 0, 1, 0)).value, shoulder.evaluate(Eigen::Quaterniond(0, 0, -1, 0)).value);
  EXPECT_NO_THROW((void)shoulder.evaluate(Eigen::Quaterniond(3, 0, 0, 0)));  // normalised
  EXPECT_THROW((void)shoulder.evaluate(Eigen::Quaterniond(0, 0, 0, 0)), jl::InvalidInputError);
  EXPECT_THROW((void)shoulder.evaluate(Eigen::Quaterniond(std::nan(""), 0, 0, 0)), jl::InvalidInputError);
  EXPECT_THROW((void)shoulder.evaluate_angles(Eigen::Vector2d(0, 0)), jl::InvalidInputError);
}

TEST(JointLimit, EulerFieldAndIntervalGradients) {
  const auto& elbow = arm_model().at("elbow");
  ASSERT_EQ(elbow.dof(), 2);
  EXPECT_EQ(elbow.sequence()->str(), "zy");
  EXPECT_TRUE(elbow.evaluate_angles(Eigen::Vector2d(90 * kDeg, 0)).valid);
  EXPECT_FALSE(elbow.evaluate_angles(Eigen::Vector2d(-40 * kDeg, 0)).valid);
  EXPECT_FALSE(elbow.evaluate_angles(Eigen::Vector2d(90 * kDeg, 130 * kDeg)).valid);
  std::mt19937_64 rng(4);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector2d a(jl::testing::uniform(rng, -0.3, 2.8), jl::testing::uniform(rng, -1.8, 1.7));
    const auto e = elbow.evaluate_angles(a);
    auto f = [&](const Eigen::VectorXd& x) { return elbow.evaluate_angles(x).value; };
    const Eigen::VectorXd fd = jl::testing::numerical_gradient(f, Eigen::VectorXd(a), 1e-8);
    ASSERT_LT((fd - e.gradient.head<2>()).norm(), 1e-3 * (1.0 + e.gradient.norm()));
  }
  const auto& wrist = arm_model().at("wrist");
  ASSERT_EQ(wrist.dof(), 1);
  const auto* r = wrist.as_interval();
  ASSERT_NE(r, nullptr);
  EXPECT_GT(r->lower, -0.5);
  EXPECT_LT(r->lower, -0.49);
  EXPECT_LT(r->upper, 0.8);
  EXPECT_GT(r->upper, 0.79);
  const auto in = wrist.evaluate_angles(Eigen::VectorXd::Constant(1, 0.7));
  EXPECT_TRUE(in.valid);
  EXPECT_NEAR(in.value, r->upper - 0.7, 1e-12);
  EXPECT_EQ(in.gradient[0], -1.0);
  EXPECT_FALSE(wrist.evaluate_angles(Eigen::VectorXd::Constant(1, -0.6)).valid);
  EXPECT_EQ(wrist.learning.samples, 59999);
}

TEST(JointLimitModelIo, RoundTripPreservesEveryAnswer) {
  const auto& model = arm_model();
  TempDir dir;
  const std::string path = (dir.path / "model.json").string();
  jl::limits::save_model(path, model);
  const auto back = jl::limits::load_model(path);
  ASSERT_EQ(back.joints().size(), model.joints().size());
  std::mt19937_64 rng(1);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Quaterniond q = jl::testing::random_rotation(rng);
    EXPECT_EQ(back.at("shoulder").evaluate(q).value, model.at("shoulder").evaluate(q).value);
    const Eigen::Vector2d a(jl::testing::uniform(rng, -0.5, 3), jl::testing::uniform(rng, -2, 2));
    EXPECT_EQ(back.at("elbow").evaluate_angles(a).value, model.at("elbow").evaluate_angles(a).value);
  }
  EXPECT_EQ(back.at("wrist").as_interval()->upper, model.at("wrist").as_interval()->upper);
  EXPECT_EQ(back.at("shoulder").learning.samples, model.at("shoulder").learning.samples);
  EXPECT_EQ(jl::limits::model_to_json(back), jl::limits::model_to_json(model));
}

TEST(JointLimitModelIo, RejectsCorruptFilesNamingTheKey) {
  const std::string good = jl::limits::model_to_json(arm_model());
  ASSERT_EQ(error_of(good), "");
  const nlohmann::json doc = nlohmann::json::parse(good);
  auto with = [&](auto&& mutate) {
    nlohmann::json d = doc;
    mutate(d);
    return error_of(d.dump());
  };
  auto expect_error = [](const std::string& msg, const std::string& needle) {
    EXPECT_NE(msg.find(needle), std::string::npos) << "message: '" << msg << "' lacks '" << needle << "'";
  };
  expect_error(error_of(good.substr(0, good.size() / 2)), "m.json: byte");
  expect_error(error_of("[]"), "expected an object");
  expect_error(with([](auto& d) { d["format"] = "other"; }), "/format");
  expect_error(with([](auto& d) { d["version"] = 99; }), "unsupported model version 99");
  expect_error(with([](auto& d) { d["version"] = "1"; }), "/version");
  expect_error(with([](auto& d) { d.erase("joints"); }), "/joints: missing");
  expect_error(with([](auto& d) { d["joints"][0].erase("name"); }), "/joints/0/name: missing");
  expect_error(with([](auto& d) { d["joints"][1]["name"] = d["joints"][0]["name"]; }), "duplicate joint");
  expect_error(with([](auto& d) { d["joints"][0]["kind"] = "cone"; }), "/joints/0/kind");
  expect_error(with([](auto& d) { d["joints"][0]["dof"] = 2; }), "/joints/0/dof");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["voxels"]["width"][17] = -0.5; }),
               "/joints/0/field/voxels/width/17: expected a positive number");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["voxels"]["center"][3] = {0.1, 0.2}; }),
               "/joints/0/field/voxels/center/3: expected 3 coordinates");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["voxels"]["center"][3][1] = "x"; }),
               "/joints/0/field/voxels/center/3/1: expected a number");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["voxels"]["depth"].erase(0); }), "same length");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["dimension"] = 2; }), "/joints/0/field/dimension");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["params"]["iso"] = 0; }), "/joints/0/field/params/iso");
  expect_error(with([](auto& d) { d["joints"][0]["field"]["params"]["iso"] = 1000.0; }), "/joints/0/field");
  expect_error(with([](auto& d) { d["joints"][1]["sequence"] = "zyx"; }), "/joints/1/sequence");
  expect_error(with([](auto& d) { d["joints"][1]["sequence"] = "qq"; }), "/joints/1/sequence");
  expect_error(with([](auto& d) { d["joints"][2]["interval"]["lower"] = 5.0; }), "/joints/2/interval");
}

TEST(JointLimitModelIo, WritesAtomically) {
  TempDir dir;
  const std::string path = (dir.path / "model.json").string();
  {
    std::ofstream(path) << "previous content";
  }
  // A failed write (directory missing) throws IoError and leaves nothing behind.
  EXPECT_THROW(jl::limits::save_model((dir.path / "missing" / "m.json").string(), arm_model()), jl::IoError);
  EXPECT_FALSE(fs::exists(dir.path / "missing"));
  jl::limits::save_model(path, arm_model());
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir.path)) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);  // no temporary left
  EXPECT_NO_THROW((void)jl::limits::load_model(path));
  EXPECT_THROW((void)jl::limits::load_model((dir.path / "absent.json").string()), jl::IoError);
}

TEST(Learn, RejectsInconsistentInputs) {
  jl::io::PoseTable a;
  a.frame = {0, 1, 2};
  a.joints.push_back({"j", 2, Eigen::MatrixXd::Zero(2, 3), 0});
  jl::io::PoseTable b = a;
  b.joints[0] = {"j", 1, Eigen::MatrixXd::Zero(1, 3), 0};
  try {
    (void)jl::limits::learn_model({a, b});
    FAIL();
  } catch (const jl::InvalidInputError& e) {
    EXPECT_NE(std::string(e.what()).find("'j'"), std::string::npos) << e.what();
  }
  jl::limits::LearnOptions o;
  o.sequences.emplace("j", jl::rotation::EulerSequence::parse("zyx"));
  EXPECT_THROW((void)jl::limits::learn_model({a}, o), jl::InvalidInputError);
  o = {};
  o.only = {"absent"};
  EXPECT_THROW((void)jl::limits::learn_model({a}, o), jl::InvalidInputError);
  jl::io::PoseTable empty;
  empty.frame = {0};
  empty.joints.push_back({"k", 2, Eigen::MatrixXd::Constant(2, 1, std::nan("")), 1});
  EXPECT_THROW((void)jl::limits::learn_model({empty}), jl::InvalidInputError);
}

// The outward margin (LearnOptions::margin_outward). A recorded trajectory: angles along a line
// (within ±0.5° of it), with a 10° stretch missing, learned with a 12° margin. A ball about
// every pose (1) fills the missing stretch and grows the set 6° across the line and beyond its
// ends; copies drawn back when they fall outside the data's closing (0) fill the stretch and do
// neither.
TEST(Learn, OutwardMarginFillsGapsWithoutGrowingAwayFromTheData) {
  std::mt19937_64 rng(11);
  const Eigen::Index n = 8000;
  jl::io::PoseTable t;
  jl::io::PoseColumn c{"j", 2, Eigen::MatrixXd(2, n), 0};
  for (Eigen::Index f = 0; f < n; ++f) {
    t.frame.push_back(f);
    const double x = jl::testing::uniform(rng, 0.0, 20.0) + (f % 2 == 0 ? 0.0 : 30.0);
    c.values.col(f) = Eigen::Vector2d(x, 10.0 + jl::testing::uniform(rng, -0.5, 0.5)) * kDeg;
  }
  t.joints.push_back(c);
  const std::vector<std::string> names{"j"};
  const auto valid = [&](const jl::limits::JointLimitModel& m, double a, double b) {
    const std::vector<std::optional<jl::limits::JointPose>> frame{jl::limits::JointPose::of_angles(a * kDeg, b * kDeg)};
    return m.evaluate(names, frame).valid();
  };
  jl::limits::LearnOptions o;
  o.margin = 12.0 * kDeg;
  const jl::limits::JointLimitModel ball = jl::limits::learn_model({t}, o);
  o.margin_outward = 0.0;
  const jl::limits::JointLimitModel closing = jl::limits::learn_model({t}, o);
  o.margin = 0.0;
  const jl::limits::JointLimitModel none = jl::limits::learn_model({t}, o);
  for (const auto* m : {&ball, &closing, &none}) {
    EXPECT_TRUE(valid(*m, 10.0, 10.0));
    EXPECT_TRUE(valid(*m, 40.0, 10.0));
  }
  // The missing stretch: filled by either margin, not without one.
  EXPECT_TRUE(valid(ball, 25.0, 10.0));
  EXPECT_TRUE(valid(closing, 25.0, 10.0));
  EXPECT_FALSE(valid(none, 25.0, 10.0));
  // 6° across the line and beyond its ends: only the ball reaches there.
  for (const auto& [a, b] : std::vector<std::pair<double, double>>{{10.0, 16.0}, {40.0, 4.0}, {-6.0, 10.0}, {56.0, 10.0}}) {
    EXPECT_TRUE(valid(ball, a, b)) << a << ", " << b;
    EXPECT_FALSE(valid(closing, a, b)) << a << ", " << b;
  }
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    o.margin = 12.0 * kDeg;
    o.margin_outward = bad;
    EXPECT_THROW((void)jl::limits::learn_model({t}, o), jl::InvalidInputError) << bad;
  }
}

TEST(Check, CountsValidUnknownAndIgnored) {
  const jl::synthetic::SyntheticArm arm;
  jl::io::PoseTable t = arm.sweep(2000, 77);
  std::mt19937_64 rng(5);
  // Frames 0..99: shoulder far outside; frame 100: shoulder unknown.
  for (Eigen::Index f = 0; f < 100; ++f) {
    t.joints[0].values.col(f) = jl::rotation::to_wxyz(arm.sample_shoulder_outside(rng, 30 * kDeg));
  }
  t.joints[0].values.col(100).setConstant(std::nan(""));
  t.joints[0].missing = 1;
  t.joints.push_back({"unknown_joint", 1, Eigen::MatrixXd::Zero(1, 2000), 0});
  const auto c = jl::limits::check_table(arm_model(), t);
  ASSERT_EQ(c.joints.size(), 2u);
  EXPECT_EQ(c.ignored, std::vector<std::string>{"unknown_joint"});
  for (std::size_t f = 0; f < 100; ++f) EXPECT_FALSE(c.frame_valid(f)) << f;
  EXPECT_FALSE(c.known(0, 100));
  EXPECT_TRUE(c.evaluated(100));  // the elbow is known
  jl::limits::CheckSummary s;
  jl::limits::accumulate(s, c);
  EXPECT_EQ(s.frames, 2000);
  EXPECT_EQ(s.evaluated, 2000);
  EXPECT_EQ(s.joints[0].joint, "shoulder");
  EXPECT_EQ(s.joints[0].evaluated, 1999);
  EXPECT_EQ(s.joints[0].missing, 1);
  EXPECT_LT(s.joints[0].min_margin, 0.0);
  EXPECT_LE(s.joints[0].valid, 1899);
  EXPECT_GE(s.joints[0].valid, 1899 - 30);  // held-out valid poses: ≥ 98 % accepted
  // A table joint with another DOF than the model's is an error naming it.
  jl::io::PoseTable bad;
  bad.frame = {0};
  bad.joints.push_back({"elbow", 1, Eigen::MatrixXd::Zero(1, 1), 0});
  EXPECT_THROW((void)jl::limits::check_table(arm_model(), bad), jl::InvalidInputError);
}

TEST(JointLimitModelIo, NumbersOutOfRangeAreDataErrors) {
  // Found by fuzzing: nlohmann throws out_of_range, not parse_error, for 1e999.
  EXPECT_THROW((void)jl::limits::model_from_json(R"({"format": "jointlimits-model", "version": 1e999})", "m.json"), jl::DataError);
  EXPECT_THROW((void)jl::limits::model_from_json("[1e999]", "m.json"), jl::DataError);
}

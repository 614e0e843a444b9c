// Tests of hierarchical limits: keyframe voxels, morphing, borrowing, gradients, files, checks.
#include <gtest/gtest.h>

#include <cmath>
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
using jl::limits::JointPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

jl::limits::LearnOptions coupled_options() {
  jl::limits::LearnOptions o;
  o.couplings = {{"shoulder", "elbow"}};
  return o;
}

// Learned once: the synthetic subject's sweep, shoulder -> elbow coupled.
const jl::limits::JointLimitModel& coupled_model() {
  static const jl::limits::JointLimitModel model = [] {
    const jl::synthetic::SyntheticArm arm;
    return jl::limits::learn_model({arm.sweep(100000, 1)}, coupled_options());
  }();
  return model;
}

// A shoulder pose with the given elevation, plane and axial rotation (degrees).
Eigen::Quaterniond shoulder(double elevation, double plane, double twist) {
  return jl::synthetic::SyntheticArm::shoulder_rotation({elevation * kDeg, plane * kDeg, twist * kDeg});
}

}  // namespace

TEST(Coupling, ConditionedElbowFollowsTheShoulderWhereTheMarginalCannot) {
  const auto& model = coupled_model();
  const jl::limits::Coupling* c = model.coupling_of("elbow");
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->parent(), "shoulder");
  const jl::synthetic::SyntheticArm arm;
  // Internally rotated humerus at low elevation: flexion is capped near 85° by the chest.
  const Eigen::Quaterniond chest = shoulder(20, 90, 70);
  const Eigen::Quaterniond open = shoulder(20, 90, -20);
  ASSERT_TRUE(arm.shoulder_valid(chest));
  ASSERT_TRUE(arm.shoulder_valid(open));
  const JointPose deep = JointPose::of_angles(130 * kDeg, 0.0);
  ASSERT_FALSE(arm.elbow_valid(chest, deep.angles));
  ASSERT_TRUE(arm.elbow_valid(open, deep.angles));
  EXPECT_TRUE(model.at("elbow").evaluate(deep).valid);  // the marginal accepts both
  EXPECT_FALSE(c->evaluate(JointPose::of_rotation(chest), deep).child.valid);
  EXPECT_TRUE(c->evaluate(JointPose::of_rotation(open), deep).child.valid);
  const JointPose light = JointPose::of_angles(45 * kDeg, 10 * kDeg);
  EXPECT_TRUE(c->evaluate(JointPose::of_rotation(chest), light).child.valid);
}

TEST(Coupling, AcceptsHeldOutValidPosesAndRejectsRecombinedOnes) {
  const auto& model = coupled_model();
  const jl::limits::Coupling& c = *model.coupling_of("elbow");
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(77);
  int held = 0, held_ok = 0, bad = 0, bad_rejected = 0, bad_marginal_rejected = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto p = arm.sample_valid(rng);
    ++held;
    held_ok += c.evaluate(JointPose::of_rotation(p.shoulder), JointPose::of_angles(p.elbow[0], p.elbow[1])).child.valid;
    // Same shoulder, elbow of another valid pose: invalid only through the coupling.
    const auto other = arm.sample_valid(rng);
    if (!arm.elbow_valid(p.shoulder, other.elbow) && arm.elbow_valid_marginal(other.elbow)) {
      ++bad;
      const JointPose e = JointPose::of_angles(other.elbow[0], other.elbow[1]);
      bad_rejected += !c.evaluate(JointPose::of_rotation(p.shoulder), e).child.valid;
      bad_marginal_rejected += !model.at("elbow").evaluate(e).valid;
    }
  }
  const double tpr = static_cast<double>(held_ok) / held;
  const double tnr = static_cast<double>(bad_rejected) / bad;
  const double tnr_marginal = static_cast<double>(bad_marginal_rejected) / bad;
  EXPECT_GT(bad, 200);
  EXPECT_GT(tpr, 0.97) << "held-out acceptance";
  // Recombined poses lie anywhere beyond the conditioned flexion limit, many just beyond it,
  // where keyframe voxels of about 20° blur the limit; the marginal rejects almost none.
  EXPECT_GT(tnr, 0.35) << "recombined rejection (marginal: " << tnr_marginal << ")";
  EXPECT_LT(tnr_marginal, 0.1);
}

TEST(Coupling, GradientsMatchFiniteDifferencesInBothJoints) {
  const jl::limits::Coupling& c = *coupled_model().coupling_of("elbow");
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(5);
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    const auto p = arm.sample_valid(rng);
    const JointPose parent = JointPose::of_rotation(p.shoulder);
    const JointPose child = JointPose::of_angles(p.elbow[0], p.elbow[1]);
    const auto e = c.evaluate(parent, child);
    const Eigen::Vector3d gp = jl::testing::numerical_tangent_gradient(
        [&](const Eigen::Quaterniond& q) { return c.value(JointPose::of_rotation(q), child); }, p.shoulder, 1e-7);
    const Eigen::VectorXd gc = jl::testing::numerical_gradient(
        [&](const Eigen::VectorXd& a) { return c.value(parent, JointPose::of_angles(a[0], a[1])); },
        Eigen::Vector2d(p.elbow), 1e-7);
    const double scale = 1.0 + e.parent_gradient.norm() + e.child.gradient.norm();
    EXPECT_NEAR((e.parent_gradient - gp).norm() / scale, 0.0, 1e-4) << i;
    EXPECT_NEAR((e.child.gradient.head<2>() - gc).norm() / scale, 0.0, 1e-4) << i;
    EXPECT_DOUBLE_EQ(e.child.value, c.value(parent, child));
    ++checked;
  }
  EXPECT_EQ(checked, 200);
}

TEST(Coupling, ValueIsContinuousAcrossKeyframeBoundaries) {
  const jl::limits::Coupling& c = *coupled_model().coupling_of("elbow");
  const JointPose child = JointPose::of_angles(90 * kDeg, 0.0);
  // Walk the shoulder through many keyframe voxels in 0.01° steps: no jump larger than what the
  // gradient allows.
  const Eigen::Quaterniond a = shoulder(10, 90, 60), b = shoulder(100, 0, -40);
  double prev = c.value(JointPose::of_rotation(a), child);
  double max_jump = 0.0;
  const int steps = 20000;
  for (int s = 1; s <= steps; ++s) {
    const double v = c.value(JointPose::of_rotation(a.slerp(static_cast<double>(s) / steps, b)), child);
    max_jump = std::max(max_jump, std::abs(v - prev));
    prev = v;
  }
  const double step_rad = jl::rotation::angular_distance(a, b) / steps;
  EXPECT_LT(max_jump, 0.05) << "largest change between poses " << step_rad / kDeg << "° apart";
}

TEST(Coupling, SparseKeyframesBorrowFromTheirAncestors) {
  const jl::synthetic::SyntheticArm arm;
  const auto table = arm.sweep(20000, 2);
  jl::limits::LearnOptions o = coupled_options();
  o.keyframes.depth = 3;
  o.keyframes.min_samples = 1000000;  // nobody has enough: everything is the root
  jl::limits::LearnReport rep;
  const auto model = jl::limits::learn_model({table}, o, &rep);
  const auto& c = *model.coupling_of("elbow");
  ASSERT_EQ(rep.couplings.size(), 1u);
  EXPECT_EQ(rep.couplings[0].report.own, 0);
  EXPECT_EQ(rep.couplings[0].report.borrowed, rep.couplings[0].report.keyframe_voxels);
  EXPECT_EQ(c.keyframes().size(), 1u);
  std::mt19937_64 rng(9);
  for (int i = 0; i < 100; ++i) {
    const auto p = arm.sample_valid(rng);
    const JointPose e = JointPose::of_angles(p.elbow[0], p.elbow[1]);
    EXPECT_DOUBLE_EQ(c.value(JointPose::of_rotation(p.shoulder), e), c.keyframes()[0].limit.value(e));
  }
  // With a modest threshold, some voxels have their own limit and the rest borrow one of an
  // ancestor, which saw more frames than the voxel itself.
  o.keyframes.depth = 2;
  o.keyframes.min_samples = 40;
  const auto model2 = jl::limits::learn_model({table}, o, &rep);
  const auto& r = rep.couplings[0].report;
  EXPECT_GT(r.own, 0);
  EXPECT_GT(r.borrowed, 0);
  for (const auto& k : model2.coupling_of("elbow")->keyframes()) EXPECT_GE(k.samples, 40);
}

TEST(Coupling, FileRoundTripKeepsEveryAnswerAndVersionOneStillLoads) {
  const auto& model = coupled_model();
  const std::string text = jl::limits::model_to_json(model);
  const auto back = jl::limits::model_from_json(text, "m.json");
  ASSERT_NE(back.coupling_of("elbow"), nullptr);
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(11);
  for (int i = 0; i < 500; ++i) {
    const auto p = arm.sample_valid(rng);
    const JointPose s = JointPose::of_rotation(i % 2 ? p.shoulder : jl::testing::random_rotation(rng));
    const JointPose e = JointPose::of_angles(p.elbow[0], p.elbow[1]);
    EXPECT_EQ(model.coupling_of("elbow")->value(s, e), back.coupling_of("elbow")->value(s, e));
  }
  // A version-1 file (no couplings) loads; couplings in a version-1 file are refused.
  nlohmann::json doc = nlohmann::json::parse(text);
  nlohmann::json v1 = doc;
  v1["version"] = 1;
  v1.erase("couplings");
  const auto old = jl::limits::model_from_json(v1.dump(), "old.json");
  EXPECT_TRUE(old.couplings().empty());
  EXPECT_EQ(old.joints().size(), 2u);
  v1["couplings"] = doc["couplings"];
  EXPECT_THROW((void)jl::limits::model_from_json(v1.dump(), "old.json"), jl::DataError);
  // Corruptions name the pointer.
  auto error = [](const nlohmann::json& d) {
    try {
      (void)jl::limits::model_from_json(d.dump(), "m.json");
    } catch (const jl::DataError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  nlohmann::json bad = doc;
  bad["couplings"][0]["nodes"][3] = 100000;
  EXPECT_NE(error(bad).find("/couplings/0/nodes/3"), std::string::npos) << error(bad);
  bad = doc;
  bad["couplings"][0]["nodes"].erase(0);
  EXPECT_NE(error(bad).find("/couplings/0/nodes"), std::string::npos) << error(bad);
  bad = doc;
  bad["couplings"][0]["keyframes"][0]["limit"]["name"] = "knee";
  EXPECT_NE(error(bad).find("/couplings/0/keyframes/0/limit/name"), std::string::npos) << error(bad);
  bad = doc;
  bad["couplings"][0]["parent"] = "hip";
  EXPECT_NE(error(bad).find("/couplings/0/parent"), std::string::npos) << error(bad);
  bad = doc;
  bad["couplings"][0]["lattice"]["width"] = -1.0;
  EXPECT_NE(error(bad).find("/couplings/0/lattice/width"), std::string::npos) << error(bad);
  bad = doc;
  bad["couplings"].push_back(doc["couplings"][0]);
  EXPECT_NE(error(bad).find("already has a parent"), std::string::npos) << error(bad);
}

TEST(Coupling, ChainsOfThreeJointsAndCyclesAreRefused) {
  // shoulder -> elbow -> wrist, the wrist's range depending on the elbow's twist.
  const jl::synthetic::SyntheticArm arm;
  jl::io::PoseTable t = arm.sweep(30000, 4);
  jl::io::PoseColumn wrist{"wrist", 1, Eigen::MatrixXd(1, static_cast<Eigen::Index>(t.frames())), 0};
  std::mt19937_64 rng(6);
  const jl::io::PoseColumn& elbow = t.joints[1];
  for (Eigen::Index f = 0; f < wrist.values.cols(); ++f) {
    const double twist = elbow.values(1, f);
    wrist.values(0, f) = twist > 0 ? jl::testing::uniform(rng, -0.2, 0.2) : jl::testing::uniform(rng, 0.5, 1.0);
  }
  t.joints.push_back(wrist);
  jl::limits::LearnOptions o = coupled_options();
  o.couplings.push_back({"elbow", "wrist"});
  o.keyframes.min_samples = 100;
  const auto model = jl::limits::learn_model({t}, o);
  ASSERT_NE(model.coupling_of("wrist"), nullptr);
  const auto& cw = *model.coupling_of("wrist");
  EXPECT_EQ(cw.parent_dof(), 2);
  const JointPose pronated = JointPose::of_angles(60 * kDeg, 50 * kDeg);
  const JointPose supinated = JointPose::of_angles(60 * kDeg, -50 * kDeg);
  EXPECT_TRUE(cw.evaluate(pronated, JointPose::of_angle(0.0)).child.valid);
  EXPECT_FALSE(cw.evaluate(supinated, JointPose::of_angle(0.0)).child.valid);
  EXPECT_TRUE(cw.evaluate(supinated, JointPose::of_angle(0.8)).child.valid);
  EXPECT_TRUE(model.at("wrist").evaluate(JointPose::of_angle(0.0)).valid);  // marginal accepts
  // A 2-DOF parent's limit joins the batch too (a 2-D field lookup).
  for (const JointPose& elbow : {pronated, supinated, JointPose::of_angles(170 * kDeg, 0.0)}) {
    const auto all = cw.evaluate(elbow, JointPose::of_angle(0.3), &model.at("wrist"), &model.at("elbow"));
    const auto pe = model.at("elbow").evaluate(elbow);
    ASSERT_TRUE(all.parent.has_value());
    EXPECT_EQ(all.parent->value, pe.value);
    EXPECT_NEAR((all.parent->gradient - pe.gradient).norm(), 0.0, 1e-12);
  }
  // The frame check walks the chain.
  const std::vector<std::string> names{"shoulder", "elbow", "wrist"};
  const std::vector<std::optional<JointPose>> frame{JointPose::of_rotation(shoulder(30, 90, 0)), supinated,
                                                    JointPose::of_angle(0.0)};
  const auto fe = model.evaluate(names, frame);
  EXPECT_TRUE(fe.conditioned[1] && fe.conditioned[2]);
  EXPECT_FALSE(fe.conditioned[0]);
  EXPECT_FALSE(fe.joints[2]->valid);
  EXPECT_FALSE(fe.valid());
  // A cycle wrist -> shoulder is refused.
  jl::limits::LearnOptions cyc = o;
  cyc.couplings.push_back({"wrist", "shoulder"});
  EXPECT_THROW((void)jl::limits::learn_model({t}, cyc), jl::InvalidInputError);
  jl::limits::LearnOptions twice = o;
  twice.couplings.push_back({"wrist", "elbow"});
  EXPECT_THROW((void)jl::limits::learn_model({t}, twice), jl::InvalidInputError);
  jl::limits::LearnOptions unknown = coupled_options();
  unknown.couplings.push_back({"hip", "elbow"});
  EXPECT_THROW((void)jl::limits::learn_model({t}, unknown), jl::InvalidInputError);
}

TEST(Coupling, TableCheckConditionsWhereTheParentIsKnownAndFallsBackElsewhere) {
  const auto& model = coupled_model();
  jl::io::PoseTable t;
  t.frame = {0, 1, 2};
  jl::io::PoseColumn s{"shoulder", 3, Eigen::MatrixXd(4, 3), 0};
  jl::io::PoseColumn e{"elbow", 2, Eigen::MatrixXd(2, 3), 0};
  const Eigen::Quaterniond chest = shoulder(20, 90, 70);
  for (int f = 0; f < 3; ++f) {
    s.values.col(f) = jl::rotation::to_wxyz(chest);
    e.values.col(f) = Eigen::Vector2d(130 * kDeg, 0.0);
  }
  s.values.col(2).setConstant(std::nan(""));
  s.missing = 1;
  t.joints = {s, e};
  const auto check = jl::limits::check_table(model, t);
  ASSERT_EQ(check.joints.size(), 2u);
  EXPECT_EQ(check.parent[1], "shoulder");
  EXPECT_FALSE(check.valid(1, 0));  // conditioned on the chest-bound shoulder
  EXPECT_TRUE(check.valid(1, 2));   // shoulder unknown: the marginal elbow
}

TEST(Coupling, BadArgumentsAreTypedErrors) {
  const auto& model = coupled_model();
  const auto& c = *model.coupling_of("elbow");
  EXPECT_THROW((void)c.evaluate(JointPose::of_angles(0, 0), JointPose::of_angles(0, 0)), jl::InvalidInputError);
  EXPECT_THROW((void)c.evaluate(JointPose::of_rotation(Eigen::Quaterniond(0, 0, 0, 0)), JointPose::of_angles(0, 0)),
               jl::InvalidInputError);
  const std::vector<JointPose> one{JointPose::of_rotation(Eigen::Quaterniond::Identity())};
  const std::vector<JointPose> none;
  jl::limits::KeyframeParams p;
  EXPECT_THROW((void)jl::limits::Coupling::learn(model.at("shoulder"), model.at("elbow"), one, none, p, {}, {}),
               jl::InvalidInputError);
  p.gather = 0.1;
  EXPECT_THROW((void)jl::limits::Coupling::learn(model.at("shoulder"), model.at("elbow"), one, one, p, {}, {}),
               jl::InvalidInputError);
  jl::limits::KeyframeLattice l;
  l.dims = {2, 1, 1};
  EXPECT_THROW((void)jl::limits::Coupling::from_parts("shoulder", 3, l, {0}, {}, {}), jl::InvalidInputError);
}

TEST(Coupling, OwnAndParentLimitsEvaluatedInTheSameBatchMatchTheirOwnEvaluations) {
  const auto& model = coupled_model();
  const auto& c = *model.coupling_of("elbow");
  const auto& own = model.at("elbow");
  const auto& shoulder = model.at("shoulder");
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(21);
  for (int i = 0; i < 300; ++i) {
    const auto p = arm.sample_valid(rng);
    const JointPose s = JointPose::of_rotation(i % 3 ? p.shoulder : jl::testing::random_rotation(rng));
    const JointPose e = JointPose::of_angles(p.elbow[0] + (i % 5 ? 0.0 : 0.4), p.elbow[1]);
    const auto both = c.evaluate(s, e, &own);
    const auto alone = c.evaluate(s, e);
    const auto o = own.evaluate(e);
    ASSERT_TRUE(both.own.has_value());
    EXPECT_EQ(both.own->value, o.value);
    EXPECT_EQ(both.own->valid, o.valid);
    EXPECT_NEAR((both.own->gradient - o.gradient).norm(), 0.0, 1e-12);
    EXPECT_EQ(both.child.value, alone.child.value);
    EXPECT_FALSE(alone.own.has_value());
    EXPECT_FALSE(both.parent.has_value());
    // With the parent's limit as well: the whole pair in one call.
    const auto all = c.evaluate(s, e, &own, &shoulder);
    const auto ps = shoulder.evaluate(s);
    ASSERT_TRUE(all.parent.has_value());
    EXPECT_EQ(all.parent->value, ps.value);
    EXPECT_EQ(all.parent->valid, ps.valid);
    EXPECT_EQ(all.parent->iso, ps.iso);
    EXPECT_NEAR((all.parent->gradient - ps.gradient).norm(), 0.0, 1e-12);
    EXPECT_EQ(all.child.value, alone.child.value);
    EXPECT_NEAR((all.child.gradient - alone.child.gradient).norm(), 0.0, 1e-12);
    EXPECT_NEAR((all.parent_gradient - alone.parent_gradient).norm(), 0.0, 1e-12);
    EXPECT_EQ(all.own->value, o.value);
    double own_value = -1.0;
    EXPECT_EQ(c.value(s, e, &own, &own_value), alone.child.value);
    EXPECT_EQ(own_value, o.value);
  }
  EXPECT_THROW((void)c.evaluate(JointPose::of_rotation(Eigen::Quaterniond::Identity()), JointPose::of_angles(0, 0), &model.at("shoulder")),
               jl::InvalidInputError);
  // A parent limit of another joint is refused.
  EXPECT_THROW((void)c.evaluate(JointPose::of_rotation(Eigen::Quaterniond::Identity()), JointPose::of_angles(0, 0), &own, &own),
               jl::InvalidInputError);
}

TEST(Coupling, ConditionedLimitAtAParentPoseEqualsTheCoupledValueBitForBit) {
  const auto& model = coupled_model();
  const auto& c = *model.coupling_of("elbow");
  const jl::synthetic::SyntheticArm arm;
  std::mt19937_64 rng(22);
  int blended = 0;
  for (int i = 0; i < 200; ++i) {
    const auto p = arm.sample_valid(rng);
    // Valid shoulders (inside the lattice, often between keyframes) and random ones (clamped);
    // every other one off unit length by rounding, as a search's interpolated poses are (a
    // quaternion normalised twice can differ in its last bits from one normalised once; the
    // coupling's rules must agree on how often).
    Eigen::Quaterniond q = i % 4 ? p.shoulder : jl::testing::random_rotation(rng);
    if (i % 2) q = q.slerp(0.37, jl::testing::random_rotation(rng).slerp(0.99, q));
    const JointPose s = JointPose::of_rotation(q);
    const jl::limits::ConditionedLimit at = c.at(s);
    blended += at.keyframes() > 1 ? 1 : 0;
    EXPECT_EQ(at.keyframes(), c.evaluate(s, JointPose::of_angles(p.elbow[0], p.elbow[1])).keyframes);
    // Several children per parent pose: the use it is made for (a search that moves the child).
    for (int k = 0; k < 5; ++k) {
      const JointPose e = JointPose::of_angles(p.elbow[0] + 0.3 * (k - 2), p.elbow[1] - 0.2 * k);
      EXPECT_EQ(at.value(e), c.value(s, e)) << "pose " << i << ", child " << k;
    }
  }
  EXPECT_GT(blended, 20);  // the blend itself is exercised, not only single keyframes
  EXPECT_THROW((void)c.at(JointPose::of_angles(0.0, 0.0)), jl::InvalidInputError);  // 2 DOF for a 3-DOF parent
  EXPECT_THROW((void)c.at(JointPose::of_rotation(Eigen::Quaterniond::Identity())).value(JointPose::of_rotation(Eigen::Quaterniond::Identity())),
               jl::InvalidInputError);  // a rotation for the 2-DOF child
  EXPECT_THROW((void)jl::limits::ConditionedLimit{}.value(JointPose::of_angles(0.0, 0.0)), jl::InvalidInputError);
}

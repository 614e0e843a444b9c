#include "jointlimits/limits/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "frame_tree.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/core/parallel.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::limits {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using detail::Frame;

Frame perturb(const Frame& f, const std::vector<int>& dof, double length, std::mt19937_64& rng) {
  int total = 0;
  for (int d : dof) total += d;
  Eigen::VectorXd dir(total);
  std::normal_distribution<double> normal(0.0, 1.0);
  do {
    for (int i = 0; i < total; ++i) dir[i] = normal(rng);
  } while (dir.norm() < 1e-9);
  dir *= length / dir.norm();
  Frame out = f;
  int o = 0;
  for (std::size_t j = 0; j < dof.size(); ++j) {
    JointPose& p = *out[j];
    if (dof[j] == 3) {
      p.rotation = rotation::plus(p.rotation, dir.segment<3>(o));
    } else {
      for (int d = 0; d < dof[j]; ++d) p.angles[d] += dir[o + d];
    }
    o += dof[j];
  }
  return out;
}

std::string degrees(double rad) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::round(rad / kDeg * 100.0) / 100.0);
  return buf;
}

}  // namespace

bool ModelLimits::valid(std::span<const std::string> names, std::span<const std::optional<JointPose>> poses) const {
  return model_.evaluate(names, poses).valid();
}

std::vector<std::string> FrameSet::joints_of(const std::vector<io::PoseTable>& tables) {
  std::vector<std::string> out;
  if (!tables.empty()) for (const auto& c : tables.front().joints) out.push_back(c.joint);
  return out;
}

FrameSet FrameSet::from_tables(const std::vector<io::PoseTable>& tables, const std::vector<std::string>& joints) {
  FrameSet s;
  s.joints = joints;
  s.dof.assign(joints.size(), 0);
  for (std::size_t t = 0; t < tables.size(); ++t) {
    std::vector<const io::PoseColumn*> cols;
    for (std::size_t j = 0; j < joints.size(); ++j) {
      const auto it = std::find_if(tables[t].joints.begin(), tables[t].joints.end(),
                                   [&](const io::PoseColumn& c) { return c.joint == joints[j]; });
      if (it == tables[t].joints.end()) {
        throw InvalidInputError("evaluation: input " + std::to_string(t + 1) + " has no joint '" + joints[j] + "'");
      }
      if (s.dof[j] == 0) s.dof[j] = it->dof;
      if (s.dof[j] != it->dof) {
        throw InvalidInputError("evaluation: joint '" + joints[j] + "' has " + std::to_string(it->dof) + " DOF in input " +
                                std::to_string(t + 1) + " and " + std::to_string(s.dof[j]) + " elsewhere");
      }
      cols.push_back(&*it);
    }
    for (Eigen::Index f = 0; f < static_cast<Eigen::Index>(tables[t].frames()); ++f) {
      Frame frame(joints.size());
      bool all = true;
      for (std::size_t j = 0; j < cols.size() && all; ++j) {
        if (!cols[j]->known(f)) {
          all = false;
          break;
        }
        frame[j] = pose_at(*cols[j], f);
      }
      if (all) s.frames.push_back(std::move(frame));
    }
  }
  return s;
}

std::vector<ProbeSet> make_probes(const FrameSet& train, const EulerBoxLimits& box, const EvaluationOptions& o) {
  if (train.frames.empty()) throw InvalidInputError("evaluation: no training frame with every joint known");
  if (train.joints.empty()) throw InvalidInputError("evaluation: the training frames have no joints");
  auto positive = [](double v, const char* what) {
    if (!(v > 0.0) || !std::isfinite(v) || v > std::numbers::pi) {
      throw InvalidInputError(std::string("evaluation: ") + what + " must be in (0, π] radians");
    }
  };
  positive(o.extreme_margin, "the extreme margin");
  positive(o.recombined_distance, "the recombined distance");
  for (double m : o.near_margins) positive(m, "every near margin");
  const std::size_t nj = train.joints.size();
  std::mt19937_64 rng(o.seed);
  auto pick = [&]() -> const Frame& {
    return train.frames[static_cast<std::size_t>(random::uniform01(rng) * static_cast<double>(train.frames.size())) %
                        train.frames.size()];
  };
  const detail::FrameTree index(train.dof, train.frames);
  std::vector<ProbeSet> out;
  auto fill = [&](std::string name, std::size_t n, auto&& make) {
    ProbeSet p{std::move(name), {train.joints, train.dof, {}}, n};
    const std::size_t attempts = n * static_cast<std::size_t>(std::max(1, o.max_attempts));
    for (std::size_t a = 0; a < attempts && p.frames.frames.size() < n; ++a) {
      if (std::optional<Frame> f = make()) p.frames.frames.push_back(std::move(*f));
    }
    out.push_back(std::move(p));
  };

  // Training ranges of the angle joints, for the uniform probes.
  std::vector<Eigen::Vector2d> lo(nj, Eigen::Vector2d::Constant(INFINITY)), hi(nj, Eigen::Vector2d::Constant(-INFINITY));
  for (const Frame& f : train.frames) {
    for (std::size_t j = 0; j < nj; ++j) {
      if (train.dof[j] == 3) continue;
      lo[j] = lo[j].cwiseMin(f[j]->angles);
      hi[j] = hi[j].cwiseMax(f[j]->angles);
    }
  }
  fill("uniform", o.uniform_probes, [&]() -> std::optional<Frame> {
    Frame f(nj);
    for (std::size_t j = 0; j < nj; ++j) {
      if (train.dof[j] == 3) {
        f[j] = JointPose::of_rotation(random::uniform_rotation(rng));
      } else {
        JointPose p{train.dof[j], Eigen::Quaterniond::Identity(), Eigen::Vector2d::Zero()};
        for (int d = 0; d < train.dof[j]; ++d) {
          p.angles[d] = random::uniform(rng, std::max(lo[j][d] - 40 * kDeg, -std::numbers::pi),
                                        std::min(hi[j][d] + 40 * kDeg, std::numbers::pi));
        }
        f[j] = p;
      }
    }
    return f;
  });

  fill("extreme " + degrees(o.extreme_margin) + "°", o.extreme_probes, [&]() -> std::optional<Frame> {
    Frame f = pick();
    const auto j = static_cast<std::size_t>(random::uniform01(rng) * static_cast<double>(nj)) % nj;
    const EulerBox* b = box.find(train.joints[j]);
    if (b == nullptr) return std::nullopt;
    Eigen::VectorXd a = box.angles(*b, *f[j]);
    const auto axis = static_cast<Eigen::Index>(random::uniform01(rng) * static_cast<double>(b->dof)) % b->dof;
    const bool upper = random::uniform01(rng) < 0.5;
    a[axis] = upper ? b->axes[static_cast<std::size_t>(axis)].upper + o.extreme_margin
                    : b->axes[static_cast<std::size_t>(axis)].lower - o.extreme_margin;
    if (std::abs(a[axis]) > std::numbers::pi) return std::nullopt;  // would wrap round
    f[j] = box.pose(*b, a);
    // Keep only probes that are really beyond the extreme in the box's own coordinates (a
    // three-axis middle angle past ±90° changes the decomposition).
    const Eigen::VectorXd back = box.angles(*b, *f[j]);
    if (std::abs(back[axis] - a[axis]) > 1e-6) return std::nullopt;
    return f;
  });

  for (double m : o.near_margins) {
    fill("near " + degrees(m) + "°", o.near_probes, [&]() -> std::optional<Frame> {
      Frame f = perturb(pick(), train.dof, m, rng);
      if (index.nearest(f) < 0.9 * m) return std::nullopt;
      return f;
    });
  }
  if (nj >= 2) {
    fill("recombined", o.recombined_probes, [&]() -> std::optional<Frame> {
      Frame f = pick();
      const Frame& other = pick();
      for (std::size_t j = 1; j < nj; ++j) f[j] = other[j];
      if (index.nearest(f) < o.recombined_distance) return std::nullopt;
      return f;
    });
  }
  return out;
}

std::vector<LimitsScore> score_limits(const std::vector<const FrameLimits*>& limits, const FrameSet& test,
                                      const std::vector<ProbeSet>& probes, const FrameLimits* truth) {
  // Per frame set, the validity under every limits object (and the truth), on every core.
  auto verdicts = [&](const FrameSet& set, const FrameLimits& l) {
    std::vector<char> v(set.frames.size(), 0);
    parallel::parallel_for(set.frames.size(), [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) v[i] = l.valid(set.joints, set.frames[i]) ? 1 : 0;
    }, 1024);
    return v;
  };
  std::vector<std::vector<char>> truth_of;
  if (truth != nullptr) for (const ProbeSet& p : probes) truth_of.push_back(verdicts(p.frames, *truth));
  std::vector<LimitsScore> out;
  for (const FrameLimits* l : limits) {
    LimitsScore s;
    s.name = l->name();
    const std::vector<char> held = verdicts(test, *l);
    s.held_out = held.size();
    s.held_out_accepted = held.empty() ? 0.0 : static_cast<double>(std::count(held.begin(), held.end(), 1)) / static_cast<double>(held.size());
    for (std::size_t p = 0; p < probes.size(); ++p) {
      const std::vector<char> v = verdicts(probes[p].frames, *l);
      ProbeScore ps;
      ps.probe = probes[p].name;
      ps.count = v.size();
      ps.rejected = v.empty() ? 0.0 : static_cast<double>(std::count(v.begin(), v.end(), 0)) / static_cast<double>(v.size());
      if (truth != nullptr) {
        std::size_t invalid = 0, rejected = 0, tp = 0, fp = 0, fn = 0, tn = 0;
        for (std::size_t i = 0; i < v.size(); ++i) {
          const bool t = truth_of[p][i] != 0;
          const bool m = v[i] != 0;
          invalid += !t;
          rejected += !t && !m;
          tp += t && m;
          fp += !t && m;
          fn += t && !m;
          tn += !t && !m;
        }
        ps.truly_invalid = invalid;
        if (invalid > 0) ps.truly_invalid_rejected = static_cast<double>(rejected) / static_cast<double>(invalid);
        if (probes[p].name == "uniform") {
          TruthScore ts;
          ts.valid = tp + fn;
          ts.invalid = fp + tn;
          ts.true_positive_rate = ts.valid > 0 ? static_cast<double>(tp) / static_cast<double>(ts.valid) : 0.0;
          ts.true_negative_rate = ts.invalid > 0 ? static_cast<double>(tn) / static_cast<double>(ts.invalid) : 0.0;
          ts.balanced_accuracy = 0.5 * (ts.true_positive_rate + ts.true_negative_rate);
          ts.iou = tp + fp + fn > 0 ? static_cast<double>(tp) / static_cast<double>(tp + fp + fn) : 0.0;
          s.truth = ts;
        }
      }
      s.probes.push_back(std::move(ps));
    }
    out.push_back(std::move(s));
  }
  return out;
}

MarginChoice choose_margin(const std::vector<io::PoseTable>& tables, const std::vector<std::string>& groups,
                           const LearnOptions& options, const std::vector<double>& candidates, double target) {
  if (tables.size() != groups.size()) throw InvalidInputError("margin selection: one group per input is needed");
  if (candidates.empty()) throw InvalidInputError("margin selection: no candidate margin");
  if (!(target > 0.0 && target <= 1.0)) throw InvalidInputError("margin selection: the target acceptance must be in (0, 1]");
  std::vector<std::string> names = groups;
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
  if (names.size() < 2) throw InvalidInputError("margin selection: cross-validation needs inputs from at least two groups");
  const std::vector<std::string> joints = FrameSet::joints_of(tables);
  std::vector<double> sorted = candidates;
  std::sort(sorted.begin(), sorted.end());
  // One fold per (candidate, left-out group), learned in parallel.
  const std::size_t folds = sorted.size() * names.size();
  std::vector<std::size_t> accepted(folds, 0), frames(folds, 0);
  parallel::parallel_for(folds, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      const double margin = sorted[k / names.size()];
      const std::string& out = names[k % names.size()];
      std::vector<io::PoseTable> train, test;
      for (std::size_t t = 0; t < tables.size(); ++t) (groups[t] == out ? test : train).push_back(tables[t]);
      LearnOptions lo = options;
      lo.margin = margin;
      const ModelLimits model("fold", learn_model(train, lo));
      const FrameSet held = FrameSet::from_tables(test, joints);
      for (const Frame& f : held.frames) accepted[k] += model.valid(held.joints, f) ? 1 : 0;
      frames[k] = held.frames.size();
    }
  }, 1);
  MarginChoice c;
  c.target = target;
  c.groups = names.size();
  c.margin = sorted.back();
  c.outward = options.margin_outward;
  bool chosen = false;
  for (std::size_t m = 0; m < sorted.size(); ++m) {
    MarginCandidate mc;
    mc.margin = sorted[m];
    mc.outward = options.margin_outward;
    std::size_t a = 0;
    for (std::size_t g = 0; g < names.size(); ++g) {
      a += accepted[m * names.size() + g];
      mc.cv_frames += frames[m * names.size() + g];
    }
    mc.cv_accepted = mc.cv_frames > 0 ? static_cast<double>(a) / static_cast<double>(mc.cv_frames) : 0.0;
    if (!chosen && mc.cv_accepted >= target) {
      c.margin = mc.margin;
      chosen = true;
    }
    c.curve.push_back(mc);
  }
  return c;
}

MarginChoice choose_margin_and_outward(const std::vector<io::PoseTable>& tables, const std::vector<std::string>& groups,
                                       const LearnOptions& options, const std::vector<double>& margins,
                                       const std::vector<double>& outwards, double target) {
  if (outwards.empty()) throw InvalidInputError("margin selection: no candidate outward fraction");
  for (double f : outwards) {
    if (!(f >= 0.0 && f <= 1.0)) throw InvalidInputError("margin selection: outward fractions must be in [0, 1]");
  }
  std::vector<double> sorted = outwards;
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  MarginChoice best;
  std::vector<MarginCandidate> curve;
  for (double f : sorted) {
    LearnOptions lo = options;
    lo.margin_outward = f;
    best = choose_margin(tables, groups, lo, margins, target);
    curve.insert(curve.end(), best.curve.begin(), best.curve.end());
    const bool reached = std::any_of(best.curve.begin(), best.curve.end(),
                                     [&](const MarginCandidate& m) { return m.cv_accepted >= target; });
    if (reached) break;
  }
  best.curve = std::move(curve);
  return best;
}

}  // namespace jointlimits::limits

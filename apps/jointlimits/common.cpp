#include "common.hpp"

#include "jointlimits/io/number_text.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <regex>
#include <sstream>

#include "jointlimits/core/error.hpp"
#include "jointlimits/io/atomic_file.hpp"

namespace jointlimits::cli {
namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The number that is the whole of `text`, or nullopt (std::stod on all of it).
std::optional<double> whole_number(const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != text.size()) return std::nullopt;
  return v;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
}  // namespace

void LearnFlags::add_to(CLI::App& app) {
  auto& v = options.voxel;
  auto& f = options.field;
  app.add_option("--sequence", sequences, "Euler sequence of a 1- or 2-DOF joint, JOINT=SEQ (e.g. elbow=zy; "
                 "lower case intrinsic, upper case extrinsic); default zy for 2 DOF, z for 1 DOF")->type_name("JOINT=SEQ");
  app.add_option("--joint", options.only, "learn only this joint (repeatable)");
  app.add_option("--iso", f.iso, "iso value: valid iff F ≥ iso")->capture_default_str();
  app.add_option("--stiffness", f.stiffness, "primitive stiffness k times voxel width")->capture_default_str();
  app.add_option("--support", f.support, "radius of influence in voxel widths (the paper says 0.5)")->capture_default_str();
  app.add_option("--points-per-voxel", v.points_per_finest_voxel,
                 "samples a finest voxel holds at the reference density (sets the resolution)")->capture_default_str();
  app.add_option("--threshold-scale", v.threshold_scale, "density threshold as a fraction of the reference density")->capture_default_str();
  app.add_option("--reference", reference, "reference density: com (around the centre of mass) or a number (points per unit volume)")->capture_default_str();
  app.add_option("--coarse-cells", v.coarse_cells, "at most this many coarse voxels along the longest side")->capture_default_str();
  app.add_option("--max-depth", v.max_depth, "finest level (-1: automatic)")->capture_default_str();
  app.add_option("--min-points", v.min_points, "isolated voxels with fewer samples are dropped as noise")->capture_default_str();
  app.add_flag("!--no-grading", v.grade_boundary, "do not refine coarse voxels on the boundary");
  app.add_option("--interval-margin", interval_margin_deg, "widen 1-DOF intervals by this many degrees")->capture_default_str();
  app.add_option("--couple", couple, "learn CHILD's limit conditioned on PARENT's pose (repeatable; default "
                 "shoulder:elbow when both joints are present)")->type_name("PARENT:CHILD");
  app.add_flag("--no-couple", no_couple, "learn every joint on its own (no hierarchy)");
  app.add_option("--keyframe-depth", options.keyframes.depth, "keyframe voxels: depth in the parent's voxel grid (-1: automatic)")->capture_default_str();
  app.add_option("--keyframe-min-samples", options.keyframes.min_samples,
                 "keyframe voxels with fewer frames borrow their ancestor's limit")->capture_default_str();
  app.add_option("--keyframe-gather", options.keyframes.gather,
                 "a keyframe learns from frames within this many keyframe widths of its centre (0.5: its own voxel)")->capture_default_str();
  app.add_option("--margin", margin, "generalisation margin in degrees, or auto (cross-validated, docs/hierarchy.md)")->capture_default_str();
  app.add_option("--margin-outward", margin_outward, "fraction of the margin by which a perturbed copy may leave the recorded data "
                 "(1: a ball around every pose; 0: fill the gaps only), or auto with --margin auto (docs/hierarchy.md)")->capture_default_str();
  app.add_option("--outward-candidates", outward_candidates, "--margin-outward auto: candidate fractions")->delimiter(',')->capture_default_str();
  app.add_option("--target-acceptance", target_acceptance, "--margin auto: smallest margin whose cross-validated acceptance reaches this")->capture_default_str();
  app.add_option("--group-by", group_by, "--margin auto: regular expression whose first match in an input's path names its group "
                 "(e.g. 's[0-9]+' for UI-PRMD subjects); default: every input its own group");
  app.add_option("--margin-candidates", margin_candidates_deg, "--margin auto: candidate margins in degrees")->delimiter(',')->capture_default_str();
}

void LearnFlags::apply_couplings(limits::LearnOptions& o, const std::vector<io::PoseTable>& tables) const {
  o.couplings.clear();
  if (no_couple) {
    if (!couple.empty()) throw InvalidInputError("--couple and --no-couple exclude each other");
    return;
  }
  for (const std::string& c : couple) {
    const auto colon = c.find(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == c.size()) {
      throw InvalidInputError("--couple '" + c + "': expected PARENT:CHILD, for example shoulder:elbow");
    }
    o.couplings.emplace_back(c.substr(0, colon), c.substr(colon + 1));
  }
  if (!couple.empty()) return;
  auto has = [&](const char* joint) {
    return !tables.empty() && std::all_of(tables.begin(), tables.end(), [&](const io::PoseTable& t) {
      return std::any_of(t.joints.begin(), t.joints.end(), [&](const io::PoseColumn& c) { return c.joint == joint; });
    });
  };
  const bool only_ok = o.only.empty() || (std::find(o.only.begin(), o.only.end(), "shoulder") != o.only.end() &&
                                          std::find(o.only.begin(), o.only.end(), "elbow") != o.only.end());
  if (has("shoulder") && has("elbow") && only_ok) o.couplings.emplace_back("shoulder", "elbow");
}

std::optional<limits::MarginChoice> LearnFlags::apply_margin(limits::LearnOptions& o, const std::vector<io::PoseTable>& tables,
                                                             const std::vector<std::string>& paths) const {
  if (margin != "auto") {
    const std::optional<double> deg = whole_number(margin);
    if (!deg || !std::isfinite(*deg) || *deg < 0.0 || *deg > 180.0) {
      throw InvalidInputError("--margin '" + margin + "': expected degrees in [0, 180] or auto");
    }
    o.margin = *deg * kDeg;
    return std::nullopt;
  }
  std::vector<std::string> groups;
  std::optional<std::regex> re;
  if (!group_by.empty()) {
    try {
      re.emplace(group_by);
    } catch (const std::regex_error& e) {
      throw InvalidInputError("--group-by '" + group_by + "': not a regular expression (" + e.what() + ")");
    }
  }
  for (const std::string& p : paths) {
    if (!re) {
      groups.push_back(p);
      continue;
    }
    std::smatch m;
    if (!std::regex_search(p, m, *re)) throw InvalidInputError("--group-by '" + group_by + "' does not match input " + p);
    groups.push_back(m.str());
  }
  std::vector<double> candidates;
  for (double d : margin_candidates_deg) candidates.push_back(d * kDeg);
  limits::MarginChoice c = margin_outward == "auto"
                               ? limits::choose_margin_and_outward(tables, groups, o, candidates, outward_candidates, target_acceptance)
                               : limits::choose_margin(tables, groups, o, candidates, target_acceptance);
  o.margin = c.margin;
  o.margin_outward = c.outward;
  return c;
}

nlohmann::json margin_json(const limits::MarginChoice& c) {
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& m : c.curve) {
    curve.push_back({{"margin_deg", m.margin / kDeg}, {"margin_outward", m.outward}, {"cv_accepted", m.cv_accepted}, {"cv_frames", m.cv_frames}});
  }
  return {{"margin_deg", c.margin / kDeg}, {"margin_outward", c.outward}, {"target_acceptance", c.target}, {"groups", c.groups}, {"curve", curve}};
}

std::string margin_setting_text(const limits::LearnOptions& o) {
  return "generalisation margin " + fmt("%.1f", o.margin / kDeg) + "°" +
         (o.margin > 0.0 && o.margin_outward < 1.0 ? ", outward fraction " + fmt("%.2f", o.margin_outward) : std::string());
}

std::string margin_text(const limits::MarginChoice& c) {
  std::ostringstream s;
  s << "generalisation margin by leave-one-group-out cross-validation over " << c.groups << " groups (target "
    << fmt("%.3f", c.target) << "):\n";
  const bool outward = std::any_of(c.curve.begin(), c.curve.end(), [](const auto& m) { return m.outward < 1.0; });
  for (const auto& m : c.curve) {
    s << "  margin " << fmt("%5.1f", m.margin / kDeg) << "°" << (outward ? ", outward " + fmt("%.2f", m.outward) : std::string())
      << ": held-out acceptance " << fmt("%.4f", m.cv_accepted) << " of " << m.cv_frames << " frames"
      << (m.margin == c.margin && m.outward == c.outward ? "  <- chosen" : "") << "\n";
  }
  return s.str();
}

limits::LearnOptions LearnFlags::resolve() const {
  limits::LearnOptions o = options;
  for (const std::string& s : sequences) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InvalidInputError("--sequence '" + s + "': expected JOINT=SEQ, for example elbow=zy");
    }
    o.sequences.insert_or_assign(s.substr(0, eq), rotation::EulerSequence::parse(s.substr(eq + 1)));
  }
  if (reference == "com") {
    o.voxel.reference = field::DensityReference::kCenterOfMass;
  } else {
    const std::optional<double> rho = whole_number(reference);
    if (!rho || !(*rho > 0.0) || !std::isfinite(*rho)) {
      throw InvalidInputError("--reference '" + reference + "': expected com or a positive number");
    }
    o.voxel.reference = field::DensityReference::kAbsolute;
    o.voxel.absolute_density = *rho;
  }
  o.interval_margin = interval_margin_deg * kDeg;
  if (margin_outward == "auto") {
    if (margin != "auto") throw InvalidInputError("--margin-outward auto needs --margin auto");
    if (outward_candidates.empty()) throw InvalidInputError("--outward-candidates: no fraction given");
    for (double f : outward_candidates) {
      if (!(f >= 0.0 && f <= 1.0)) throw InvalidInputError("--outward-candidates: " + fmt("%g", f) + " is not a fraction in [0, 1]");
    }
  } else {
    const std::optional<double> f = whole_number(margin_outward);
    if (!f || !(*f >= 0.0 && *f <= 1.0)) {
      throw InvalidInputError("--margin-outward '" + margin_outward + "': expected a fraction in [0, 1] or auto");
    }
    o.margin_outward = *f;
  }
  return o;
}

void InputFlags::add_to(CLI::App& app) {
  app.add_option("--side", side, "arm(s) of motion-capture inputs: right, left (mirrored into the right-arm convention), both, "
                 "or moving (per input, the arm whose shoulder moves most)")
      ->capture_default_str()->check(CLI::IsMember({"right", "left", "both", "moving"}));
  app.add_option("--marker-map", marker_map, "JSON marker map for C3D/TRC inputs (docs/capture.md); default Plug-in Gait names");
  app.add_option("--asf", asf, "ASF skeleton for AMC inputs (default: found beside the AMC)");
  app.add_option("--joints", joints, "skeleton inputs: instead of the arm, 'leg' (hip, knee, ankle of --side) or "
                 "COLUMN=JOINT,... (local rotations of any skeleton joints, e.g. hip=RightHip,knee=RightKnee)");
  app.add_option("--bvh-unit", bvh_unit, "metres per BVH length unit")->capture_default_str();
  app.add_option("--straight-arm", straight_arm_deg,
                 "degrees: a marker triangle flatter than this uses the forearm fallback for the humeral twist")->capture_default_str();
}

capture::InputOptions InputFlags::resolve() const {
  capture::InputOptions o;
  if (joints == "leg") {
    o.legs = true;
  } else if (!joints.empty()) {
    o.skeleton_joints = capture::parse_joint_selection(joints);
  }
  if (side == "right") o.sides = {capture::Side::kRight};
  else if (side == "left") o.sides = {capture::Side::kLeft};
  else if (side == "both") o.sides = {capture::Side::kRight, capture::Side::kLeft};
  else if (side == "moving") {
    o.sides = {capture::Side::kRight, capture::Side::kLeft};
    o.moving_side_only = true;
  } else {
    throw InvalidInputError("--side '" + side + "': expected right, left, both or moving");
  }
  if (!marker_map.empty()) o.marker_map = capture::MarkerMap::load(marker_map);
  o.asf = asf;
  if (!(bvh_unit > 0.0) || !std::isfinite(bvh_unit)) throw InvalidInputError("--bvh-unit must be a positive number");
  o.bvh_length_unit = bvh_unit;
  if (!(straight_arm_deg >= 0.0 && straight_arm_deg < 90.0)) throw InvalidInputError("--straight-arm must be in [0, 90) degrees");
  o.arm.min_triangle_angle_deg = straight_arm_deg;
  return o;
}

std::vector<capture::Input> load_inputs(const std::vector<std::string>& paths, const InputFlags& flags, const GlobalOptions& g) {
  const capture::InputOptions o = flags.resolve();
  std::vector<capture::Input> out;
  for (const std::string& p : paths) {
    if (show_progress(g)) std::cerr << "reading " << p << "\n";
    out.push_back(capture::load_input(p, o));
  }
  return out;
}

nlohmann::json inputs_json(const std::vector<capture::Input>& inputs) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& in : inputs) {
    nlohmann::json o = {{"path", in.path}, {"format", capture::format_name(in.format)}};
    if (!in.skeleton_map.empty()) o["skeleton_map"] = in.skeleton_map;
    nlohmann::json arms = nlohmann::json::array();
    for (const auto& r : in.arms) {
      arms.push_back({{"side", capture::side_name(r.side)},
                      {"frames", r.frames},
                      {"shoulder_frames", r.shoulder_frames},
                      {"elbow_frames", r.elbow_frames},
                      {"skipped_missing", r.skipped_missing},
                      {"straight_arm_frames", r.straight_arm_frames},
                      {"straight_arm_assumed_twist", r.straight_arm_assumed},
                      {"straight_arm_skipped", r.straight_arm_skipped},
                      {"thorax_fallback_frames", r.thorax_fallback_frames},
                      {"min_w", r.shoulder_frames > 0 ? nlohmann::json(r.min_w) : nlohmann::json(nullptr)},
                      {"elbow_residual_rms_deg", r.elbow_residual_rms_deg},
                      {"elbow_residual_max_deg", r.elbow_residual_max_deg}});
    }
    if (!in.arms.empty()) o["arms"] = arms;
    a.push_back(o);
  }
  return a;
}

std::string inputs_text(const std::vector<capture::Input>& inputs) {
  std::ostringstream s;
  for (const auto& in : inputs) {
    for (const auto& r : in.arms) {
      s << in.path << " (" << capture::format_name(in.format) << ", " << capture::side_name(r.side) << " arm): "
        << r.shoulder_frames << " of " << r.frames << " frames used, " << r.skipped_missing << " skipped (missing markers)";
      if (r.straight_arm_frames + r.straight_arm_assumed + r.straight_arm_skipped > 0) {
        s << ", straight arm: " << r.straight_arm_frames << " frames with the twist of the nearest bent-arm frame, "
          << r.straight_arm_assumed << " with a neutral forearm assumed (elbow unknown), " << r.straight_arm_skipped << " skipped";
      }
      if (r.thorax_fallback_frames > 0) s << ", " << r.thorax_fallback_frames << " thorax fallback";
      if (r.shoulder_frames > 0) s << ", smallest w " << fmt("%.3f", r.min_w);
      if (r.elbow_frames > 0) s << ", elbow off-plane residual RMS " << fmt("%.1f", r.elbow_residual_rms_deg) << "°";
      s << "\n";
    }
  }
  return s.str();
}

bool show_progress(const GlobalOptions& g) { return !g.quiet && ::isatty(STDERR_FILENO) == 1; }

std::string number(double v) { return io::number_text(v); }

void write_output(const std::string& path, const std::string& text) {
  if (path == "-") {
    std::cout << text;
    std::cout.flush();
    return;
  }
  io::write_file_atomically(path, [&](std::ostream& out) { out << text; });
}

nlohmann::json learn_report_json(const limits::LearnReport& report, const limits::JointLimitModel& model) {
  nlohmann::json joints = nlohmann::json::object();
  for (const auto& s : report.joints) {
    const limits::JointLimit& j = model.at(s.name);
    nlohmann::json o = {{"dof", s.dof}, {"kind", limits::kind_name(j.kind())}, {"samples", s.samples}, {"missing", s.missing}};
    if (j.as_field2()) o["primitives"] = j.as_field2()->voxels().size();
    if (j.as_field3()) o["primitives"] = j.as_field3()->voxels().size();
    if (j.dof() > 1) {
      o["samples_dropped"] = j.learning.samples_dropped;
      o["max_depth"] = j.learning.max_depth;
    }
    if (const auto* r = j.as_interval()) o["interval"] = {r->lower, r->upper};
    joints[s.name] = o;
  }
  nlohmann::json couplings = nlohmann::json::array();
  for (const auto& c : report.couplings) {
    const auto& r = c.report;
    couplings.push_back({{"parent", c.parent}, {"child", c.child}, {"paired_frames", r.paired}, {"keyframe_depth", r.depth},
                         {"keyframe_width", r.width}, {"keyframe_voxels", r.keyframe_voxels}, {"own", r.own},
                         {"borrowed", r.borrowed}, {"keyframes", r.keyframes}});
  }
  return {{"frames", report.frames}, {"joints", joints}, {"couplings", couplings}};
}

std::string learn_report_text(const limits::LearnReport& report, const limits::JointLimitModel& model) {
  std::ostringstream s;
  s << "learned " << report.joints.size() << " joint(s) from " << report.frames << " frame(s)\n";
  for (const auto& st : report.joints) {
    const limits::JointLimit& j = model.at(st.name);
    s << "  " << st.name << ": " << st.dof << " DOF, " << limits::kind_name(j.kind()) << ", " << st.samples
      << " samples (" << st.missing << " frames unknown)";
    std::size_t prims = 0;
    if (j.as_field2()) prims = j.as_field2()->voxels().size();
    if (j.as_field3()) prims = j.as_field3()->voxels().size();
    if (prims) s << ", " << prims << " primitives, depth ≤ " << j.learning.max_depth << ", " << j.learning.samples_dropped << " noise samples dropped";
    if (const auto* r = j.as_interval()) s << ", [" << fmt("%.2f", r->lower / kDeg) << "°, " << fmt("%.2f", r->upper / kDeg) << "°]";
    s << "\n";
  }
  for (const auto& c : report.couplings) {
    const auto& r = c.report;
    s << "  " << c.child << " conditioned on " << c.parent << ": " << r.paired << " paired frames, keyframe voxels of width "
      << fmt("%.4f", r.width) << " (depth " << r.depth << "), " << r.keyframe_voxels << " seen: " << r.own
      << " with their own limit, " << r.borrowed << " borrowing an ancestor's; " << r.keyframes << " keyframe limits\n";
  }
  return s.str();
}

nlohmann::json accuracy_json(const synthetic::AccuracyReport& r) {
  auto joint = [](const synthetic::JointAccuracy& a) {
    nlohmann::json outside = nlohmann::json::object();
    for (std::size_t i = 0; i < a.margins_deg.size(); ++i) outside[fmt("%g", a.margins_deg[i])] = a.outside_rejected[i];
    return nlohmann::json{{"held_out_accepted", a.held_out_accepted},
                          {"uniform_valid", a.uniform_valid},
                          {"uniform_invalid", a.uniform_invalid},
                          {"uniform_valid_accepted", a.uniform_valid_accepted},
                          {"uniform_invalid_rejected", a.uniform_invalid_rejected},
                          {"balanced_accuracy", a.balanced_accuracy},
                          {"iou", a.iou},
                          {"outside_rejected_by_margin_deg", outside}};
  };
  return {{r.shoulder.joint, joint(r.shoulder)}, {r.elbow.joint, joint(r.elbow)}};
}

std::string accuracy_text(const synthetic::AccuracyReport& r) {
  std::ostringstream s;
  auto pct = [](double x) { return fmt("%6.2f %%", 100.0 * x); };
  s << "accuracy against the synthetic subject's ground truth\n";
  s << "                                        shoulder    elbow*\n";
  s << "  held-out valid poses accepted        " << pct(r.shoulder.held_out_accepted) << "  " << pct(r.elbow.held_out_accepted) << "\n";
  s << "  uniform random poses: valid accepted " << pct(r.shoulder.uniform_valid_accepted) << "  " << pct(r.elbow.uniform_valid_accepted) << "\n";
  s << "  uniform random poses: invalid rej.   " << pct(r.shoulder.uniform_invalid_rejected) << "  " << pct(r.elbow.uniform_invalid_rejected) << "\n";
  s << "  balanced accuracy                    " << pct(r.shoulder.balanced_accuracy) << "  " << pct(r.elbow.balanced_accuracy) << "\n";
  s << "  intersection over union              " << pct(r.shoulder.iou) << "  " << pct(r.elbow.iou) << "\n";
  for (std::size_t i = 0; i < r.shoulder.margins_deg.size(); ++i) {
    s << "  poses " << fmt("%4.0f", r.shoulder.margins_deg[i]) << "° outside rejected        " << pct(r.shoulder.outside_rejected[i])
      << "  " << pct(r.elbow.outside_rejected[i]) << "\n";
  }
  s << "  * the elbow's own limit against its range marginalised over the shoulder\n";
  return s.str();
}

}  // namespace jointlimits::cli

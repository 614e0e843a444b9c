// jointlimits synth -o POSES.csv: poses of the built-in synthetic subject.
#include <iostream>
#include <numbers>
#include <memory>

#include "common.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/io/c3d.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/synthetic/markers.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "jointlimits/synthetic/arm.hpp"

namespace jointlimits::cli {

void register_synth(CLI::App& app, GlobalOptions& g) {
  struct State {
    std::string output;
    std::size_t frames = 100000;
    std::uint64_t seed = 1;
    std::string kind = "valid";
    double margin_deg = 10.0;
    std::string markers;
    double noise_mm = 0.0;
  };
  auto st = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("synth", "write poses of the built-in synthetic subject as a pose table");
  cmd->add_option("-o,--output", st->output, "pose table to write ('-' for stdout)")->required();
  cmd->add_option("--frames", st->frames, "number of frames")->capture_default_str()->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
  cmd->add_option("--seed", st->seed, "random seed")->capture_default_str();
  cmd->add_option("--kind", st->kind,
                  "valid: a range-of-motion sweep; outside: shoulder poses --margin degrees beyond its limits "
                  "(elbow valid); uniform: uniform random shoulder rotations (elbow valid); uniform-all: uniform random shoulder "
                  "rotations and elbow angles uniform in [-180°, 180°)²")
      ->capture_default_str()->check(CLI::IsMember({"valid", "outside", "uniform", "uniform-all"}));
  cmd->add_option("--margin", st->margin_deg, "degrees beyond the boundary for --kind outside")->capture_default_str();
  cmd->add_option("--markers", st->markers, "also write the poses as Plug-in Gait markers of the synthetic body to this C3D file");
  cmd->add_option("--noise", st->noise_mm, "marker noise, millimetres (standard deviation)")->capture_default_str();
  cmd->callback([st, &g]() {
    const synthetic::SyntheticArm arm;
    io::PoseTable t = arm.sweep(st->frames, st->seed);
    if (st->kind != "valid") {
      std::mt19937_64 rng(st->seed ^ 0x9e3779b97f4a7c15ULL);
      io::PoseColumn& sh = t.joints[0];
      for (Eigen::Index f = 0; f < sh.values.cols(); ++f) {
        const Eigen::Quaterniond q = st->kind == "outside"
                                         ? arm.sample_shoulder_outside(rng, st->margin_deg * 3.14159265358979323846 / 180.0)
                                         : random::uniform_rotation(rng);
        sh.values.col(f) = rotation::to_wxyz(q);
        if (st->kind == "uniform-all") {
          t.joints[1].values.col(f) = Eigen::Vector2d(random::uniform(rng, -std::numbers::pi, std::numbers::pi),
                                                      random::uniform(rng, -std::numbers::pi, std::numbers::pi));
        }
      }
    }
    if (!st->markers.empty()) {
      synthetic::MarkerOptions mo;
      mo.noise_sigma = st->noise_mm * 1e-3;
      mo.seed = st->seed;
      io::write_c3d(st->markers, synthetic::arm_markers(t, mo));
    }
    if (st->output == "-") {
      io::write_pose_table(std::cout, t);
    } else {
      io::write_pose_table(st->output, t);
      if (!g.quiet) std::cerr << "wrote " << t.frames() << " frames to " << st->output << "\n";
    }
  });
}

}  // namespace jointlimits::cli

#pragma once
// Test support: the HIERARCHY section of a Bandai-Namco-like BVH skeleton (the built-in
// "bandai-namco-bvh" map: Hips, Spine, Chest, Neck, Head, Shoulder/UpperArm/LowerArm/Hand per
// side, optionally UpperLeg/LowerLeg/Foot), Y up, facing +z, the subject's right at −x, every
// bone along ±x at rest, offsets in centimetres. Every joint has "Zrotation Xrotation Yrotation"
// except the forearms, whose channel order is given; the root also has "X/Y/Zposition". The
// MOTION section is the caller's, channels in this joint order: Hips (6), Spine, Chest, Neck,
// Head, Shoulder_L, UpperArm_L, LowerArm_L, Hand_L, Shoulder_R, UpperArm_R, LowerArm_R, Hand_R,
// then with legs UpperLeg_L, LowerLeg_L, Foot_L, UpperLeg_R, LowerLeg_R, Foot_R (3 each).
#include <sstream>
#include <string>
#include <utility>

namespace jointlimits::test_support {

inline std::string bandai_hierarchy(const std::string& forearm_channels, bool legs) {
  std::ostringstream h;
  h << "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
       "  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
       "    JOINT Chest\n    {\n      OFFSET 0 20 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
       "      JOINT Neck\n      {\n        OFFSET 0 20 -2\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
       "        JOINT Head\n        {\n          OFFSET 0 10 1\n          CHANNELS 3 Zrotation Xrotation Yrotation\n"
       "          End Site\n          {\n            OFFSET 0 15 0\n          }\n        }\n      }\n";
  for (const auto& [side, s] : {std::pair<const char*, int>{"L", 1}, {"R", -1}}) {
    h << "      JOINT Shoulder_" << side << "\n      {\n        OFFSET " << 3 * s << " 17 -2\n"
      << "        CHANNELS 3 Zrotation Xrotation Yrotation\n"
      << "        JOINT UpperArm_" << side << "\n        {\n          OFFSET " << 15 * s << " 0 0\n"
      << "          CHANNELS 3 Zrotation Xrotation Yrotation\n"
      << "          JOINT LowerArm_" << side << "\n          {\n            OFFSET " << 28 * s << " 0 0\n"
      << "            CHANNELS 3 " << forearm_channels << "\n"
      << "            JOINT Hand_" << side << "\n            {\n              OFFSET " << 25 * s << " 0 0\n"
      << "              CHANNELS 3 Zrotation Xrotation Yrotation\n"
      << "              End Site\n              {\n                OFFSET " << 15 * s << " 0 0\n              }\n"
      << "            }\n          }\n        }\n      }\n";
  }
  h << "    }\n  }\n";
  if (legs) {
    for (const auto& [side, s] : {std::pair<const char*, int>{"L", 1}, {"R", -1}}) {
      h << "  JOINT UpperLeg_" << side << "\n  {\n    OFFSET " << 9 * s << " -5 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        << "    JOINT LowerLeg_" << side << "\n    {\n      OFFSET 0 -42 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
        << "      JOINT Foot_" << side << "\n      {\n        OFFSET 0 -40 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
        << "        End Site\n        {\n          OFFSET 0 -6 12\n        }\n      }\n    }\n  }\n";
    }
  }
  h << "}\n";
  return h.str();
}

}  // namespace jointlimits::test_support

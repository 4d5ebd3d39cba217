// The plant without LCM, under a given input, reporting its energy terms: the physics checks.
#pragma once

#include "plant/simulator.hpp"

namespace plant {

// u_i(t) = amplitude_i * sin(2 pi hz t + 2 pi i / 3), or amplitude_i when hz is 0, held per
// period. Runs params.steps periods and prints one JSON object on stdout.
int run_open_loop(Simulator& sim, const Vec3& amplitude, double hz);

}  // namespace plant

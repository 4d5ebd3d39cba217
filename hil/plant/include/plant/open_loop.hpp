// The plant without LCM, under a given input, reporting its energy terms: the physics checks.
#pragma once

#include "plant/simulator.hpp"

namespace plant
{

// u_i(t) = amplitude_i * sin(2 pi hz t + 2 pi i / 3), or amplitude_i when hz is 0, held per
// period. Runs params.steps periods and prints one JSON object on stdout.
int run_open_loop(Simulator &sim, const Vec3 &amplitude, double hz);

// Prints the state derivative at the initial state (x0, v0) for input u: Xddot_C and the
// armature currents, for checks against Eq. (11) of the host model.
int print_derivative(const Simulator &sim, const Vec3 &u);

} // namespace plant

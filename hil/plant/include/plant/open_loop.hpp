// The plant without LCM, under a given input, reporting its energy terms: the physics checks.
#pragma once

#include "plant/faults.hpp"
#include "plant/simulator.hpp"

namespace plant
{

// u_i(t) = amplitude_i * sin(2 pi hz t + 2 pi i / 3), or amplitude_i when hz is 0, held per
// period, every bridge driven. Runs params.steps periods with the (physical) faults' schedule
// and prints one JSON object on stdout; with `trace`, also every step's readings and state.
int run_open_loop(Simulator &sim, const Vec3 &amplitude, double hz, FaultSchedule &faults, bool trace);

// Prints the state derivative at the initial state (x0, v0) for input u, with the faults
// active at t = 0: Xddot_C and the armature currents, for checks against Eq. (11) of the host model.
int print_derivative(Simulator &sim, const Vec3 &u, FaultSchedule &faults);

} // namespace plant

// The true parameters of one plant run, and how to set them from `key=value` strings.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace plant
{

struct Params {
    // Rigid body (Table 1, Table 2, Section 5).
    double mass_kg = 40.0;                      // M
    double load_mass_kg = 6.0;                  // m
    double load_offset_m = 0.2;                 // r0, C to G
    double load_angle_rad = 1.5707963267948966; // alpha
    double inertia_kgm2 = 0.68;                 // I
    double wheel_distance_m = 0.423;            // l
    // DC motors (Table 3).
    double armature_resistance_ohm = 0.56;
    double back_emf_v_s_per_rad = 0.021;
    double torque_constant_nm_per_a = 0.028;
    double gear_ratio = 1.0;
    double wheel_inertia_kgm2 = 0.0096;
    double viscous_friction_nm_s_per_rad = 0.054;
    double supply_voltage_v = 12.0;
    double wheel_radius_m = 0.017;
    // Eq. (9)-(10) drop J; 1 adds its reflected inertia J/r^2 per wheel.
    bool include_wheel_inertia = false;
    // Coulomb friction at each wheel rim, N, opposing the wheel's motion (docs/paper-errata.md, erratum 7).
    std::array<double, 3> coulomb_friction_n{ 0.0, 0.0, 0.0 };
    // sign(v) is smoothed as tanh(v / width) so RK4 sees a continuous force.
    double coulomb_smoothing_mps = 1e-3;
    // Timing and the motor-controller board.
    double control_period_s = 0.001;
    int substeps = 4; // RK4 steps per control period
    int pwm_period_counts = 4096;
    int encoder_counts_per_rev = 8192;
    double encoder_noise_counts = 0.0; // standard deviation of additive reading noise
    std::uint64_t seed = 1;
    // |u| the bridges can apply: 1 = the supply voltage; larger lifts the limit (paper flavour).
    double u_limit = 1.0;
    // Initial state of C.
    std::array<double, 3> x0{ 0.0, 0.0, 0.0 };
    std::array<double, 3> v0{ 0.0, 0.0, 0.0 };
    int steps = 1000;
    double divergence_radius_m = 100.0;
};

// Sets one field from its name and text ("a,b,c" for a vector). Returns an error message,
// empty on success.
std::string set_param(Params &p, const std::string &key, const std::string &value);

// Checks the values a run cannot start with; returns an error message, empty if fine.
std::string validate(const Params &p);

// The whole of `text` as a finite number (strtod's syntax); false for anything else.
bool parse_finite(const std::string &text, double &out);

} // namespace plant

// One plant run: the state, the board's quantisation (PWM in, encoders out) and the clock.
#pragma once

#include <array>
#include <cstdint>
#include <random>
#include <string>

#include "plant/dynamics.hpp"

namespace plant
{

// What the firmware sent for one step, as the H-bridges and the bench see it.
struct Command {
    std::array<std::int32_t, 3> duty_q20{};    // saturated u, Q11.20
    std::array<std::int32_t, 3> pwm_compare{}; // 0..pwm_period
    std::array<std::int8_t, 3> direction{};    // +1, -1, 0
    // Over CAN the command is the compare value and the direction, without the duty: the
    // compare, round(|duty| * period), may then exceed the period when the limit is lifted,
    // and it is what the bridges apply.
    bool counts_given = false;
    std::array<std::int32_t, 3> compare_counts{};
};

class Simulator
{
  public:
    explicit Simulator(const Params &p);

    // What the bridges apply. A driven bridge (direction +-1) within the supply limit
    // (u_limit <= 1) applies u = direction * compare / period, clamped to the period; with the
    // limit lifted the duty itself, quantised to the PWM step and clamped to +-u_limit. A bridge
    // that is off (direction 0) applies no voltage and conducts for compare / period of the
    // cycle: 0 coasts, more brakes (firmware/include/ot_board.h).
    Drive applied_input(const Command &c) const;

    // Integrates one control period with `substeps` RK4 steps, the drive held.
    void step(const Drive &d);
    void step(const Vec3 &u)
    {
        step(Drive(u));
    }

    // The robot's condition from now on (fault windows).
    void set_conditions(const Conditions &c)
    {
        dyn_.set_conditions(c);
    }

    // What the counters would read before the floor: angle * cpr / 2 pi + the reading noise.
    std::array<double, 3> encoder_readings();
    // A reading as the free-running counter gives it: floor, wrapped to int32.
    static std::int32_t counter(double reading);
    // Free-running wheel counters: floor(angle * cpr / 2 pi + noise), wrapped to int32.
    std::array<std::int32_t, 3> encoder_counts();

    // Empty while the state is finite and within the divergence radius; else the reason.
    std::string divergence() const;

    const State &state() const
    {
        return s_;
    }
    const Dynamics &dynamics() const
    {
        return dyn_;
    }
    const Electrical &last_electrical() const
    {
        return el_;
    }
    std::int64_t step_index() const
    {
        return k_;
    }
    std::int64_t utime() const;

  private:
    Params p_;
    Dynamics dyn_;
    State s_;
    Electrical el_;
    std::int64_t k_ = 0;
    mutable std::int64_t utime_step_ = -1, utime_ = 0; // utime() of step utime_step_
    std::mt19937_64 rng_;
    std::normal_distribution<double> noise_{ 0.0, 1.0 };
};

} // namespace plant

#include "plant/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace plant
{

Simulator::Simulator(const Params &p) : p_(p), dyn_(p), s_(initial_state(p)), rng_(p.seed)
{
    el_.voltage.setZero();
    el_.current.setZero();
}

Drive Simulator::applied_input(const Command &c) const
{
    Drive d;
    const double period = p_.pwm_period_counts;
    for (int i = 0; i < 3; ++i) {
        if (c.direction[i] == 0) {
            // Off: coast with compare 0, brake (both low sides on) for compare / period otherwise.
            const double compare = c.counts_given ? c.compare_counts[i] : c.pwm_compare[i];
            d.u(i) = 0.0;
            d.conduction(i) = std::clamp(compare, 0.0, period) / period;
            continue;
        }
        const double dir = c.direction[i] > 0 ? 1.0 : -1.0;
        if (p_.u_limit <= 1.0) {
            const double compare = std::clamp<double>(c.pwm_compare[i], 0.0, period);
            d.u(i) = std::min(dir * compare / period, p_.u_limit);
            d.u(i) = std::max(d.u(i), -p_.u_limit);
        } else {
            const double duty = c.duty_q20[i] / 1048576.0;
            // direction times magnitude keeps the sign of a duty that rounds to 0 (a -0.0)
            const double counts = c.counts_given ? dir * c.compare_counts[i] : std::round(duty * period);
            d.u(i) = std::clamp(counts / period, -p_.u_limit, p_.u_limit);
        }
    }
    return d;
}

void Simulator::step(const Drive &d)
{
    const double h = p_.control_period_s / p_.substeps;
    for (int j = 0; j < p_.substeps; ++j)
        s_ = dyn_.rk4(s_, d, h);
    dyn_.derivative(s_, d, &el_);
    ++k_;
}

std::array<double, 3> Simulator::encoder_readings()
{
    std::array<double, 3> out{};
    const double scale = p_.encoder_counts_per_rev / (2.0 * M_PI);
    for (int i = 0; i < 3; ++i) {
        out[i] = s_(6 + i) * scale;
        if (p_.encoder_noise_counts > 0)
            out[i] += p_.encoder_noise_counts * noise_(rng_);
    }
    return out;
}

std::int32_t Simulator::counter(double reading)
{
    // Two's-complement wrap, as a hardware counter does.
    const auto wide = static_cast<std::int64_t>(std::floor(reading));
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(wide));
}

std::array<std::int32_t, 3> Simulator::encoder_counts()
{
    const std::array<double, 3> reading = encoder_readings();
    std::array<std::int32_t, 3> out{};
    for (int i = 0; i < 3; ++i)
        out[i] = counter(reading[i]);
    return out;
}

std::string Simulator::divergence() const
{
    if (!s_.allFinite())
        return "the state is not finite";
    const double radius = std::hypot(s_(0), s_(1));
    if (radius > p_.divergence_radius_m) {
        std::ostringstream os;
        os << "the robot is " << radius << " m from the origin (limit " << p_.divergence_radius_m << " m)";
        return os.str();
    }
    return "";
}

std::int64_t Simulator::utime() const
{
    // read several times a step (the sample, the inbox, the faults, the state): worked out once
    if (utime_step_ != k_) {
        utime_ = static_cast<std::int64_t>(std::llround(k_ * p_.control_period_s * 1e6));
        utime_step_ = k_;
    }
    return utime_;
}

} // namespace plant

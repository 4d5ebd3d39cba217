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

Vec3 Simulator::applied_input(const Command &c) const
{
    Vec3 u;
    const double period = p_.pwm_period_counts;
    for (int i = 0; i < 3; ++i) {
        if (p_.u_limit <= 1.0) {
            const double compare = std::clamp<double>(c.pwm_compare[i], 0.0, period);
            const double dir = c.direction[i] > 0 ? 1.0 : (c.direction[i] < 0 ? -1.0 : 0.0);
            u(i) = std::min(dir * compare / period, p_.u_limit);
            u(i) = std::max(u(i), -p_.u_limit);
        } else {
            const double duty = c.duty_q20[i] / 1048576.0;
            // direction times magnitude keeps the sign of a duty that rounds to 0 (a -0.0)
            const double dir = c.direction[i] > 0 ? 1.0 : (c.direction[i] < 0 ? -1.0 : 0.0);
            const double counts = c.counts_given ? dir * c.compare_counts[i] : std::round(duty * period);
            u(i) = std::clamp(counts / period, -p_.u_limit, p_.u_limit);
        }
    }
    return u;
}

void Simulator::step(const Vec3 &u)
{
    const double h = p_.control_period_s / p_.substeps;
    for (int j = 0; j < p_.substeps; ++j)
        s_ = dyn_.rk4(s_, u, h);
    dyn_.derivative(s_, u, &el_);
    ++k_;
}

std::array<std::int32_t, 3> Simulator::encoder_counts()
{
    std::array<std::int32_t, 3> out{};
    const double scale = p_.encoder_counts_per_rev / (2.0 * M_PI);
    for (int i = 0; i < 3; ++i) {
        double reading = s_(6 + i) * scale;
        if (p_.encoder_noise_counts > 0)
            reading += p_.encoder_noise_counts * noise_(rng_);
        // Two's-complement wrap, as a hardware counter does.
        const auto wide = static_cast<std::int64_t>(std::floor(reading));
        out[i] = static_cast<std::int32_t>(static_cast<std::uint32_t>(wide));
    }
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
    return static_cast<std::int64_t>(std::llround(k_ * p_.control_period_s * 1e6));
}

} // namespace plant

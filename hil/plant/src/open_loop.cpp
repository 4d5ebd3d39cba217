#include "plant/open_loop.hpp"

#include <cmath>
#include <cstdio>

namespace plant
{
namespace
{

void print_vec(const char *name, const Vec3 &v, const char *tail)
{
    std::printf("\"%s\": [%.17g, %.17g, %.17g]%s", name, v(0), v(1), v(2), tail);
}

} // namespace

int run_open_loop(Simulator &sim, const Vec3 &amplitude, double hz)
{
    const Params &p = sim.dynamics().params();
    const Dynamics &dyn = sim.dynamics();
    auto g_velocity = [&](const State &s) -> Vec3 { return dyn.t_mat(s(2)) * s.segment<3>(3); };
    const double ke0 = dyn.kinetic_energy(sim.state());
    const Vec3 xg0 = g_velocity(sim.state());
    double peak_u = 0.0;
    for (int k = 0; k < p.steps; ++k) {
        const double t = k * p.control_period_s;
        Vec3 u;
        for (int i = 0; i < 3; ++i)
            u(i) = hz > 0 ? amplitude(i) * std::sin(2 * M_PI * hz * t + 2 * M_PI * i / 3.0) : amplitude(i);
        peak_u = std::max(peak_u, u.cwiseAbs().maxCoeff());
        sim.step(u);
        const std::string why = sim.divergence();
        if (!why.empty()) {
            std::fprintf(stderr, "error: the plant diverged at step %d: %s\n", k, why.c_str());
            return 6;
        }
    }
    const State &s = sim.state();
    std::printf("{\"steps\": %d, \"duration_s\": %.17g, \"peak_abs_u\": %.17g, ", p.steps,
                p.steps * p.control_period_s, peak_u);
    std::printf("\"kinetic_energy_initial_j\": %.17g, \"kinetic_energy_final_j\": %.17g, ", ke0,
                dyn.kinetic_energy(s));
    static const char *names[kEnergyCount] = { "electrical_j", "joule_j",   "back_emf_j",
                                               "motor_mech_j", "viscous_j", "coulomb_j" };
    for (int e = 0; e < kEnergyCount; ++e)
        std::printf("\"%s\": %.17g, ", names[e], s(9 + e));
    print_vec("g_velocity_initial", xg0, ", ");
    print_vec("g_velocity_final", g_velocity(s), ", ");
    print_vec("pose_final", s.segment<3>(0), "}\n");
    return 0;
}

int print_derivative(const Simulator &sim, const Vec3 &u)
{
    Electrical el;
    const State d = sim.dynamics().derivative(sim.state(), u, &el);
    std::printf("{");
    print_vec("xddot", d.segment<3>(3), ", ");
    print_vec("current", el.current, ", ");
    print_vec("rim_speed", sim.dynamics().rim_speeds(sim.state()), "}\n");
    return 0;
}

} // namespace plant

#include "plant/open_loop.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

namespace plant
{
namespace
{

void print_vec(const char *name, const Vec3 &v, const char *tail)
{
    std::printf("\"%s\": [%.17g, %.17g, %.17g]%s", name, v(0), v(1), v(2), tail);
}

// Per step k: the counters read at t_k, and the state at t_{k+1} after integrating step k.
struct Trace {
    std::vector<std::array<std::int32_t, 3>> encoder;
    std::vector<Vec3> rim_speed, current, voltage, velocity;

    void print_series(const char *name, const std::vector<Vec3> &series, const char *tail) const
    {
        std::printf("\"%s\": [", name);
        for (std::size_t k = 0; k < series.size(); ++k)
            std::printf("%s[%.17g, %.17g, %.17g]", k ? ", " : "", series[k](0), series[k](1), series[k](2));
        std::printf("]%s", tail);
    }
    void print() const
    {
        std::printf("\"trace\": {\"encoder\": [");
        for (std::size_t k = 0; k < encoder.size(); ++k)
            std::printf("%s[%d, %d, %d]", k ? ", " : "", encoder[k][0], encoder[k][1], encoder[k][2]);
        std::printf("], ");
        print_series("rim_speed", rim_speed, ", ");
        print_series("current", current, ", ");
        print_series("voltage", voltage, ", ");
        print_series("velocity", velocity, "}, ");
    }
};

} // namespace

int run_open_loop(Simulator &sim, const Vec3 &amplitude, double hz, FaultSchedule &faults, bool trace)
{
    const Params &p = sim.dynamics().params();
    const Dynamics &dyn = sim.dynamics();
    auto g_velocity = [&](const State &s) -> Vec3 { return dyn.t_mat(s(2)) * s.segment<3>(3); };
    const double ke0 = dyn.kinetic_energy(sim.state());
    const Vec3 xg0 = g_velocity(sim.state());
    double peak_u = 0.0;
    Trace tr;
    StepFaults sf;
    std::vector<FaultEvent> events;
    for (int k = 0; k < p.steps; ++k) {
        if (!faults.empty()) {
            faults.enter(k, sim.utime(), sf, events);
            if (!(sf.conditions == dyn.conditions()))
                sim.set_conditions(sf.conditions);
        }
        if (trace)
            tr.encoder.push_back(faults.sense(sim.encoder_readings()));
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
        if (trace) {
            tr.rim_speed.push_back(dyn.rim_speeds(sim.state()));
            tr.current.push_back(sim.last_electrical().current);
            tr.voltage.push_back(sim.last_electrical().voltage);
            tr.velocity.push_back(sim.state().segment<3>(3));
        }
    }
    events.clear();
    faults.close(events);
    const State &s = sim.state();
    std::printf("{\"steps\": %d, \"duration_s\": %.17g, \"peak_abs_u\": %.17g, ", p.steps,
                p.steps * p.control_period_s, peak_u);
    std::printf("\"kinetic_energy_initial_j\": %.17g, \"kinetic_energy_final_j\": %.17g, ", ke0,
                dyn.kinetic_energy(s));
    static const char *names[kEnergyCount] = { "electrical_j", "joule_j",   "back_emf_j", "motor_mech_j",
                                               "viscous_j",    "coulomb_j", "contact_j" };
    for (int e = 0; e < kEnergyCount; ++e)
        std::printf("\"%s\": %.17g, ", names[e], s(9 + e));
    const Vec3 rim = dyn.rim_speeds(s);
    print_vec("g_velocity_initial", xg0, ", ");
    print_vec("g_velocity_final", g_velocity(s), ", ");
    print_vec("velocity_final", s.segment<3>(3), ", ");
    print_vec("rim_speed_final", rim, ", ");
    print_vec("wheel_speed_final", rim / p.wheel_radius_m, ", ");
    print_vec("current_final", sim.last_electrical().current, ", ");
    print_vec("voltage_final", sim.last_electrical().voltage, ", ");
    if (trace)
        tr.print();
    std::printf("\"faults\": %s, ", faults.result_json().c_str());
    print_vec("pose_final", s.segment<3>(0), "}\n");
    return 0;
}

int print_derivative(Simulator &sim, const Vec3 &u, FaultSchedule &faults)
{
    StepFaults sf;
    std::vector<FaultEvent> events;
    faults.enter(0, sim.utime(), sf, events);
    sim.set_conditions(sf.conditions);
    Electrical el;
    const State d = sim.dynamics().derivative(sim.state(), Drive(u), &el);
    std::printf("{");
    print_vec("xddot", d.segment<3>(3), ", ");
    print_vec("current", el.current, ", ");
    print_vec("rim_speed", sim.dynamics().rim_speeds(sim.state()), "}\n");
    return 0;
}

} // namespace plant

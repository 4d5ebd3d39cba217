#include "plant/lockstep.hpp"

#include <chrono>
#include <cstdio>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "omnitrack/actuators_t.hpp"
#include "omnitrack/plant_state_t.hpp"
#include "omnitrack/sensors_t.hpp"

namespace plant {
namespace {

using Clock = std::chrono::steady_clock;

struct Inbox {
    int expected = 0;       // seq of the command being waited for
    bool received = false;
    bool out_of_order = false;
    int stale = 0;          // answers to earlier steps (repeated step-0 sensors)
    int bad_seq = 0;
    Command command;

    void on_actuators(const lcm::ReceiveBuffer*, const std::string&,
                      const omnitrack::actuators_t* msg) {
        if (received) { ++stale; return; }
        if (msg->seq < expected) { ++stale; return; }
        if (msg->seq > expected) { out_of_order = true; bad_seq = msg->seq; return; }
        for (int i = 0; i < 3; ++i) {
            command.duty_q20[i] = msg->duty_q20[i];
            command.pwm_compare[i] = msg->pwm_compare[i];
            command.direction[i] = msg->direction[i];
        }
        received = true;
    }
};

void fill_plant_state(const Simulator& sim, omnitrack::plant_state_t& m) {
    const State& s = sim.state();
    const Electrical& el = sim.last_electrical();
    m.utime = sim.utime();
    m.seq = static_cast<int32_t>(sim.step_index());
    const Vec3 w = sim.dynamics().rim_speeds(s) / sim.dynamics().params().wheel_radius_m;
    for (int i = 0; i < 3; ++i) {
        m.x[i] = s(i);
        m.v[i] = s(3 + i);
        m.wheel_speed[i] = w(i);
        m.current[i] = el.current(i);
        m.voltage[i] = el.voltage(i);
    }
    m.energy_electrical_j = s(9 + kElectrical);
    m.kinetic_energy_j = sim.dynamics().kinetic_energy(s);
}

void print_result(const Simulator& sim, const Inbox& inbox, double wall_s) {
    const State& s = sim.state();
    std::printf("result {\"steps\": %lld, \"stale_commands\": %d, \"wall_s\": %.6f, "
                "\"energy_electrical_j\": %.17g}\n",
                static_cast<long long>(sim.step_index()), inbox.stale, wall_s,
                s(9 + kElectrical));
    std::fflush(stdout);
}

}  // namespace

int run_lockstep(Simulator& sim, const LockstepOptions& opt) {
    lcm::LCM lcm(opt.lcm_url);
    if (!lcm.good()) {
        std::fprintf(stderr, "error: cannot open LCM at %s\n", opt.lcm_url.c_str());
        return kLcmError;
    }
    Inbox inbox;
    lcm.subscribe(opt.prefix + "ACTUATORS", &Inbox::on_actuators, &inbox);
    const std::string ch_sensors = opt.prefix + "SENSORS", ch_plant = opt.prefix + "PLANT";
    const int steps = sim.dynamics().params().steps;
    const double period = sim.dynamics().params().control_period_s;

    omnitrack::sensors_t sensors;
    omnitrack::plant_state_t plant_msg;
    auto publish_sensors = [&]() {
        sensors.utime = sim.utime();
        sensors.seq = static_cast<int32_t>(sim.step_index());
        const auto counts = sim.encoder_counts();
        for (int i = 0; i < 3; ++i) sensors.encoder[i] = counts[i];
        lcm.publish(ch_sensors, &sensors);
    };

    const auto start = Clock::now();
    fill_plant_state(sim, plant_msg);
    lcm.publish(ch_plant, &plant_msg);
    publish_sensors();
    for (int k = 0; k < steps; ++k) {
        inbox.expected = k;
        inbox.received = false;
        const double timeout = k == 0 ? opt.startup_timeout_s : opt.step_timeout_s;
        const auto sent = Clock::now();
        auto last_send = sent;
        while (!inbox.received) {
            const auto now = Clock::now();
            const double waited = std::chrono::duration<double>(now - sent).count();
            if (waited > timeout) {
                std::fprintf(stderr, "error: lost the command of step %d: no actuators within %g s\n",
                             k, timeout);
                return kLostCommand;
            }
            // Until the firmware is configured nobody answers; repeat the same readings.
            if (k == 0 && std::chrono::duration<double>(now - last_send).count() > opt.startup_resend_s) {
                lcm.publish(ch_sensors, &sensors);
                last_send = now;
            }
            const int wait_ms = k == 0 ? 20 : 200;
            if (lcm.handleTimeout(wait_ms) < 0) {
                std::fprintf(stderr, "error: LCM receive failed at step %d\n", k);
                return kLcmError;
            }
            if (inbox.out_of_order) {
                std::fprintf(stderr, "error: out-of-order command: got seq %d while waiting for %d\n",
                             inbox.bad_seq, k);
                return kOutOfOrder;
            }
        }
        if (k == 0) {
            std::printf("started\n");
            std::fflush(stdout);
        }
        sim.step(sim.applied_input(inbox.command));
        const std::string why = sim.divergence();
        if (!why.empty()) {
            std::fprintf(stderr, "error: the plant diverged at step %d: %s\n", k, why.c_str());
            return kDiverged;
        }
        fill_plant_state(sim, plant_msg);
        lcm.publish(ch_plant, &plant_msg);
        if (k + 1 < steps) {
            if (opt.realtime)
                std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                          std::chrono::duration<double>((k + 1) * period)));
            publish_sensors();
        }
        if (opt.progress_every > 0 && (k + 1) % opt.progress_every == 0) {
            std::printf("progress %d %d\n", k + 1, steps);
            std::fflush(stdout);
        }
    }
    // Answers still in flight belong to no step; count them without waiting.
    while (lcm.handleTimeout(0) > 0) {}
    print_result(sim, inbox, std::chrono::duration<double>(Clock::now() - start).count());
    return kOk;
}

}  // namespace plant

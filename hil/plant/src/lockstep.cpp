#include "plant/lockstep.hpp"

#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include <lcm/lcm-cpp.hpp>

#include "omnitrack/actuators_t.hpp"
#include "omnitrack/plant_state_t.hpp"
#include "omnitrack/run_control_t.hpp"
#include "omnitrack/sensors_t.hpp"
#include "ot_protocol.h"

namespace plant
{
namespace
{

using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int)
{
    g_stop = 1;
}

// Every message of the run arrives here: it is logged, and the awaited command is taken.
struct Inbox {
    std::string actuators_channel;
    std::string run_channel;
    bool stop_seen = false; // the bench's stop command, which ends the run's log
    lcm::LogFile *log = nullptr;
    bool log_failed = false;
    int expected = 0; // seq of the command being waited for
    bool received = false;
    bool out_of_order = false;
    int stale = 0; // answers to earlier steps (repeated step-0 sensors)
    int bad_seq = 0;
    Command command;

    void record(std::int64_t utime, const std::string &channel, const void *data, unsigned size)
    {
        if (!log)
            return;
        lcm::LogEvent ev;
        ev.timestamp = utime;
        ev.channel = channel;
        ev.datalen = size;
        ev.data = const_cast<void *>(data);
        if (log->writeEvent(&ev) != 0)
            log_failed = true;
    }

    void on_message(const lcm::ReceiveBuffer *rbuf, const std::string &channel)
    {
        record(rbuf->recv_utime, channel, rbuf->data, rbuf->data_size);
        if (channel == run_channel) {
            omnitrack::run_control_t run;
            if (run.decode(rbuf->data, 0, rbuf->data_size) >= 0 && run.command == OT_CMD_STOP)
                stop_seen = true;
            return;
        }
        if (channel != actuators_channel)
            return;
        omnitrack::actuators_t msg;
        if (msg.decode(rbuf->data, 0, rbuf->data_size) < 0)
            return;
        if (received || msg.seq < expected) {
            ++stale;
            return;
        }
        if (msg.seq > expected) {
            out_of_order = true;
            bad_seq = msg.seq;
            return;
        }
        for (int i = 0; i < 3; ++i) {
            command.duty_q20[i] = msg.duty_q20[i];
            command.pwm_compare[i] = msg.pwm_compare[i];
            command.direction[i] = msg.direction[i];
        }
        received = true;
    }
};

void fill_plant_state(const Simulator &sim, omnitrack::plant_state_t &m)
{
    const State &s = sim.state();
    const Electrical &el = sim.last_electrical();
    m.utime = sim.utime();
    m.seq = static_cast<int32_t>(sim.step_index());
    const Vec3 w = sim.dynamics().rim_speeds(s) / sim.dynamics().params().wheel_radius_m;
    for (int i = 0; i < 3; ++i) {
        m.x[i] = s(i);
        m.v[i] = s(3 + i);
        m.wheel_speed[i] = w(i);
        m.wheel_angle[i] = s(6 + i);
        m.current[i] = el.current(i);
        m.voltage[i] = el.voltage(i);
    }
    m.energy_electrical_j = s(9 + kElectrical);
    m.kinetic_energy_j = sim.dynamics().kinetic_energy(s);
}

std::int64_t wall_utime()
{
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

// Publishes and logs one of the plant's own messages; the plant does not subscribe to its
// own channels, so the loopback copy costs no dispatch.
template <class Msg> void publish(lcm::LCM &lcm, Inbox &inbox, const std::string &channel, const Msg &msg)
{
    std::uint8_t buf[512];
    const int size = msg.encode(buf, 0, sizeof buf);
    lcm.publish(channel, buf, static_cast<unsigned>(size));
    inbox.record(wall_utime(), channel, buf, static_cast<unsigned>(size));
}

double seconds_since(Clock::time_point t)
{
    return std::chrono::duration<double>(Clock::now() - t).count();
}

} // namespace

int run_lockstep(Simulator &sim, const LockstepOptions &opt)
{
    std::signal(SIGTERM, on_signal);
    std::signal(SIGINT, on_signal);
    lcm::LCM lcm(opt.lcm_url);
    if (!lcm.good()) {
        std::fprintf(stderr, "error: cannot open LCM at %s\n", opt.lcm_url.c_str());
        return kLcmError;
    }
    std::unique_ptr<lcm::LogFile> log;
    if (!opt.log_path.empty()) {
        log = std::make_unique<lcm::LogFile>(opt.log_path, "w");
        if (!log->good()) {
            std::fprintf(stderr, "error: cannot write the log %s\n", opt.log_path.c_str());
            return kLogError;
        }
        // About 700 bytes a step: a large buffer turns 4 KB writes into 1 MB ones.
        std::setvbuf(log->getFilePtr(), nullptr, _IOFBF, 1 << 20);
    }
    Inbox inbox;
    inbox.actuators_channel = opt.prefix + "ACTUATORS";
    inbox.run_channel = opt.prefix + "RUN";
    inbox.log = log.get();
    // Every channel of the run except the plant's own (docs/interfaces.md).
    lcm::Subscription *sub =
        lcm.subscribe(opt.prefix + "(ACTUATORS|TELEMETRY|RUN|BENCH|PATH)", &Inbox::on_message, &inbox);
    sub->setQueueCapacity(1 << 20); // never drop a message the log should hold
    const std::string ch_sensors = opt.prefix + "SENSORS", ch_plant = opt.prefix + "PLANT";
    const int steps = sim.dynamics().params().steps;
    const double period = sim.dynamics().params().control_period_s;

    omnitrack::sensors_t sensors;
    omnitrack::plant_state_t plant_msg;
    auto publish_sensors = [&]() {
        sensors.utime = sim.utime();
        sensors.seq = static_cast<int32_t>(sim.step_index());
        const auto counts = sim.encoder_counts();
        for (int i = 0; i < 3; ++i)
            sensors.encoder[i] = counts[i];
        publish(lcm, inbox, ch_sensors, sensors);
    };
    // Every exit closes the log (the LogFile destructor), so what was recorded stays readable.
    auto fail = [&](int status, const char *fmt, int a, int b) {
        std::fprintf(stderr, fmt, a, b);
        std::fflush(stderr);
        return status;
    };

    auto stepping = Clock::now();
    fill_plant_state(sim, plant_msg);
    publish(lcm, inbox, ch_plant, plant_msg);
    publish_sensors();
    for (int k = 0; k < steps; ++k) {
        inbox.expected = k;
        inbox.received = false;
        const double timeout = k == 0 ? opt.startup_timeout_s : opt.step_timeout_s;
        const auto sent = Clock::now();
        auto last_send = sent;
        while (!inbox.received) {
            if (g_stop)
                return fail(kStopped, "error: stopped by a signal at step %d of %d\n", k, steps);
            if (seconds_since(sent) > timeout)
                return fail(kLostCommand, "error: lost the command of step %d: no actuators within %d ms\n",
                            k, static_cast<int>(timeout * 1000));
            // Until the firmware is configured nobody answers; repeat the same readings.
            if (k == 0 && seconds_since(last_send) > opt.startup_resend_s) {
                publish(lcm, inbox, ch_sensors, sensors);
                last_send = Clock::now();
            }
            if (lcm.handleTimeout(k == 0 ? 20 : 200) < 0 && !g_stop)
                return fail(kLcmError, "error: LCM receive failed at step %d of %d\n", k, steps);
            if (inbox.out_of_order)
                return fail(kOutOfOrder, "error: out-of-order command: got seq %d while waiting for %d\n",
                            inbox.bad_seq, k);
            if (inbox.log_failed)
                return fail(kLogError, "error: writing the log failed at step %d of %d\n", k, steps);
        }
        if (k == 0) {
            // Stepping (and real-time pacing) starts once the firmware has answered step 0.
            stepping = Clock::now();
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
        publish(lcm, inbox, ch_plant, plant_msg);
        if (k + 1 < steps) {
            if (opt.realtime)
                std::this_thread::sleep_until(stepping
                                              + std::chrono::duration_cast<Clock::duration>(
                                                  std::chrono::duration<double>((k + 1) * period)));
            publish_sensors();
        }
        if (opt.progress_every > 0 && (k + 1) % opt.progress_every == 0) {
            if (log)
                std::fflush(log->getFilePtr());
            std::printf("progress %d %d\n", k + 1, steps);
            std::fflush(stdout);
        }
    }
    const double loop_s = seconds_since(stepping);
    // Tell the bench the last step is done; its stop command belongs in the log, so wait for it.
    std::printf("stepped %d\n", steps);
    std::fflush(stdout);
    const auto stop_deadline =
        Clock::now()
        + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(opt.stop_wait_s));
    while (!g_stop && !inbox.stop_seen && Clock::now() < stop_deadline)
        lcm.handleTimeout(20);
    // The last telemetry and our own last messages are still in flight: log until quiet.
    const int quiet_ms = static_cast<int>(opt.drain_s * 1000);
    while (!g_stop && lcm.handleTimeout(quiet_ms) > 0) {}
    std::printf("result {\"steps\": %d, \"stale_commands\": %d, \"wall_s\": %.6f, "
                "\"energy_electrical_j\": %.17g}\n",
                steps, inbox.stale, loop_s, sim.state()(9 + kElectrical));
    std::fflush(stdout);
    return inbox.log_failed ? kLogError : kOk;
}

} // namespace plant

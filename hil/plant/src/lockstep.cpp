#include "plant/lockstep.hpp"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <limits>
#include <memory>
#include <poll.h>
#include <thread>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "omnitrack/actuators_t.hpp"
#include "omnitrack/plant_state_t.hpp"
#include "omnitrack/run_control_t.hpp"
#include "omnitrack/sensors_t.hpp"
#include "omnitrack/telemetry_t.hpp"
#include "ot_protocol.h"
#include "plant/can_port.hpp"

extern "C" {
#include "ot_can.h"
#include "ot_can_e2e.h"
}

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

// A CAN run's frames from the firmware: BRIDGES is the awaited command; TEL_STEP, which follows
// it, completes the step's ACTUATORS and TELEMETRY for the log, decoded to the LCM run's channels.
// Slow telemetry (TEL_DESIRED, TEL_ESTIMATE, TEL_U) fills those fields on the steps it covers;
// the others are NaN, since the bus does not carry them at full rate.
struct CanInbox {
    Inbox *inbox = nullptr;
    int node = 1;
    double period = 4096.0;
    std::string ch_actuators, ch_telemetry;
    int refused = 0; // frames from the firmware with a bad length or CRC
    bool pending = false;
    omnitrack::actuators_t act;
    int slow_step = -1; // low 16 bits of the step the slow frames describe
    double x_d[3], x_est[3], u[3];

    CanInbox()
    {
        clear_slow();
    }
    void clear_slow()
    {
        const double nan = std::numeric_limits<double>::quiet_NaN();
        for (int i = 0; i < 3; ++i)
            x_d[i] = x_est[i] = u[i] = nan;
        slow_step = -1;
    }

    template <class Msg> void record(const std::string &channel, const Msg &m)
    {
        std::uint8_t buf[1024];
        const int size = m.encode(buf, 0, sizeof buf);
        inbox->record(std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count(),
                      channel, buf, static_cast<unsigned>(size));
    }

    void on_bridges(const ot_can_frame_t &f, std::int64_t utime)
    {
        struct ot_can_bridges_t b;
        ot_can_bridges_unpack(&b, f.data, f.len);
        const int expected = inbox->expected;
        if (inbox->received || b.step != static_cast<std::uint8_t>(expected)) {
            if (inbox->received || b.step == static_cast<std::uint8_t>(expected - 1)) {
                ++inbox->stale;
            } else {
                inbox->out_of_order = true;
                inbox->bad_seq = (expected & ~0xFF) | b.step;
            }
            return;
        }
        const std::int32_t c[3] = { b.compare0, b.compare1, b.compare2 };
        const std::int8_t dir[3] = { b.direction0, b.direction1, b.direction2 };
        Command &cmd = inbox->command;
        cmd.counts_given = true;
        act.utime = utime;
        act.seq = expected;
        for (int i = 0; i < 3; ++i) {
            cmd.compare_counts[i] = c[i];
            cmd.pwm_compare[i] = std::min<std::int32_t>(c[i], static_cast<std::int32_t>(period));
            cmd.direction[i] = dir[i];
            // the duty as the bridges apply it: the firmware's own is not on the bus
            cmd.duty_q20[i] = static_cast<std::int32_t>(std::llround(dir[i] * c[i] * 1048576.0 / period));
            act.duty_q20[i] = cmd.duty_q20[i];
            act.pwm_compare[i] = cmd.pwm_compare[i];
            act.direction[i] = cmd.direction[i];
        }
        act.status = 0;
        pending = true;
        inbox->received = true;
    }

    void on_tel_step(const ot_can_frame_t &f)
    {
        if (!pending)
            return;
        struct ot_can_tel_step_t s;
        ot_can_tel_step_unpack(&s, f.data, f.len);
        act.status = s.status;
        record(ch_actuators, act);
        omnitrack::telemetry_t t;
        const double nan = std::numeric_limits<double>::quiet_NaN();
        const bool slow = slow_step == (act.seq & 0xFFFF);
        t.utime = act.utime;
        t.seq = act.seq;
        const std::int16_t uh[3] = { s.u_h0, s.u_h1, s.u_h2 };
        for (int i = 0; i < 3; ++i) {
            t.x_d[i] = slow ? x_d[i] : nan;
            t.x_est[i] = slow ? x_est[i] : nan;
            t.u[i] = slow ? u[i] : nan;
            t.v_d[i] = t.a_d[i] = t.v_est[i] = nan;
            t.u_h[i] = uh[i] / 2048.0;
            t.duty[i] = inbox->command.direction[i] * inbox->command.compare_counts[i] / period;
            t.e[i] = slow ? x_d[i] - x_est[i] : nan;
        }
        if (slow)
            t.e[2] = std::remainder(t.e[2], 2.0 * M_PI);
        t.status = s.status;
        record(ch_telemetry, t);
        pending = false;
        clear_slow();
    }

    void on_frame(const ot_can_frame_t &f, std::int64_t utime)
    {
        if (ot_can_node_of(f.id) != node || f.len != 8)
            return; // the bench's frames and other nodes' are in the candump log only
        const std::uint16_t cmd = ot_can_cmd_of(f.id);
        if (cmd == OT_CAN_BRIDGES_FRAME_ID || cmd == OT_CAN_HEARTBEAT_FRAME_ID) {
            if (!ot_can_e2e_intact(&f)) {
                ++refused;
                return;
            }
        }
        if (cmd == OT_CAN_BRIDGES_FRAME_ID) {
            on_bridges(f, utime);
        } else if (cmd == OT_CAN_TEL_STEP_FRAME_ID) {
            on_tel_step(f);
        } else if (cmd == OT_CAN_TEL_DESIRED_FRAME_ID || cmd == OT_CAN_TEL_ESTIMATE_FRAME_ID) {
            struct ot_can_tel_desired_t p;
            ot_can_tel_desired_unpack(&p, f.data, f.len);
            double *dst = cmd == OT_CAN_TEL_DESIRED_FRAME_ID ? x_d : x_est;
            dst[0] = p.x / 1048576.0;
            dst[1] = p.y / 1048576.0;
            dst[2] = p.th / 4096.0;
        } else if (cmd == OT_CAN_TEL_U_FRAME_ID) {
            struct ot_can_tel_u_t m;
            ot_can_tel_u_unpack(&m, f.data, f.len);
            u[0] = m.u0 / 2048.0;
            u[1] = m.u1 / 2048.0;
            u[2] = m.u2 / 2048.0;
            slow_step = m.step;
        }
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
    std::unique_ptr<CanPort> can;
    CanInbox can_inbox;
    if (!opt.can.empty()) {
        std::string err;
        can = CanPort::open(opt.can, opt.can_log, &err);
        if (!can) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return kCanError;
        }
        can_inbox.inbox = &inbox;
        can_inbox.node = opt.can_node;
        can_inbox.period = sim.dynamics().params().pwm_period_counts;
        can_inbox.ch_actuators = opt.prefix + "ACTUATORS";
        can_inbox.ch_telemetry = opt.prefix + "TELEMETRY";
    }
    std::vector<ot_can_frame_t> frames;
    // Waits up to timeout_ms for LCM or CAN traffic and handles it: >0 handled, 0 quiet, <0 failed.
    auto pump = [&](int timeout_ms) -> int {
        if (!can)
            return lcm.handleTimeout(timeout_ms);
        pollfd fds[2] = { { lcm.getFileno(), POLLIN, 0 }, { can->fd(), POLLIN, 0 } };
        const int ready = ::poll(fds, 2, timeout_ms);
        if (ready <= 0)
            return ready < 0 && errno != EINTR ? -1 : 0;
        if ((fds[0].revents & POLLIN) && lcm.handle() != 0)
            return -1;
        if (fds[1].revents & (POLLIN | POLLHUP | POLLERR)) {
            frames.clear();
            if (!can->receive(frames))
                return -1;
            for (const auto &f : frames)
                can_inbox.on_frame(f, sim.utime());
        }
        return 1;
    };
    // Every channel of the run except the plant's own (docs/interfaces.md).
    lcm::Subscription *sub =
        lcm.subscribe(opt.prefix + "(ACTUATORS|TELEMETRY|RUN|BENCH|PATH)", &Inbox::on_message, &inbox);
    sub->setQueueCapacity(1 << 20); // never drop a message the log should hold
    const std::string ch_sensors = opt.prefix + "SENSORS", ch_plant = opt.prefix + "PLANT";
    const int steps = sim.dynamics().params().steps;
    const double period = sim.dynamics().params().control_period_s;

    omnitrack::sensors_t sensors;
    omnitrack::plant_state_t plant_msg;
    ot_can_frame_t sensors_frame{};
    auto send_sensors = [&]() {
        if (!can) {
            publish(lcm, inbox, ch_sensors, sensors);
            return true;
        }
        std::uint8_t buf[128];
        const int size = sensors.encode(buf, 0, sizeof buf);
        inbox.record(wall_utime(), ch_sensors, buf, static_cast<unsigned>(size));
        return can->send(sensors_frame);
    };
    auto publish_sensors = [&]() {
        sensors.utime = sim.utime();
        sensors.seq = static_cast<int32_t>(sim.step_index());
        const auto counts = sim.encoder_counts();
        for (int i = 0; i < 3; ++i)
            sensors.encoder[i] = counts[i];
        if (can) {
            struct ot_can_sensors_t s = { static_cast<std::uint16_t>(counts[0]),
                                          static_cast<std::uint16_t>(counts[1]),
                                          static_cast<std::uint16_t>(counts[2]),
                                          static_cast<std::uint8_t>(sensors.seq), 0 };
            sensors_frame.id = ot_can_id(static_cast<std::uint8_t>(opt.can_node), OT_CAN_SENSORS_FRAME_ID);
            sensors_frame.len = OT_CAN_SENSORS_LENGTH;
            ot_can_sensors_pack(sensors_frame.data, &s, sizeof sensors_frame.data);
            ot_can_e2e_seal(&sensors_frame);
        }
        return send_sensors();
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
    if (!publish_sensors())
        return fail(kCanError, "error: CAN send failed at step %d of %d\n", 0, steps);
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
                send_sensors();
                last_send = Clock::now();
            }
            if (pump(k == 0 ? 20 : 200) < 0 && !g_stop)
                return fail(can ? kCanError : kLcmError,
                            can ? "error: CAN receive failed at step %d of %d\n"
                                : "error: LCM receive failed at step %d of %d\n",
                            k, steps);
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
            if (!publish_sensors())
                return fail(kCanError, "error: CAN send failed at step %d of %d\n", k + 1, steps);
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
        pump(20);
    // The last telemetry and our own last messages are still in flight: log until quiet.
    const int quiet_ms = static_cast<int>(opt.drain_s * 1000);
    while (!g_stop && pump(quiet_ms) > 0) {}
    std::printf("result {\"steps\": %d, \"stale_commands\": %d, \"wall_s\": %.6f, "
                "\"energy_electrical_j\": %.17g, \"can_refused\": %d}\n",
                steps, inbox.stale, loop_s, sim.state()(9 + kElectrical), can_inbox.refused);
    std::fflush(stdout);
    return inbox.log_failed ? kLogError : kOk;
}

} // namespace plant

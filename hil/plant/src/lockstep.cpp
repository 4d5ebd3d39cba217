#include "plant/lockstep.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <poll.h>
#include <sys/resource.h>
#include <thread>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "omnitrack/fault_t.hpp"
#include "omnitrack/plant_state_t.hpp"
#include "omnitrack/sensors_t.hpp"
#include "ot_protocol.h"
#include "plant/can_port.hpp"
#include "plant/inbox.hpp"
#include "plant/sil.hpp"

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

void fill_plant_state(const Simulator &sim, std::int64_t session, omnitrack::plant_state_t &m)
{
    const State &s = sim.state();
    const Electrical &el = sim.last_electrical();
    m.utime = sim.utime();
    m.session = session;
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

// The wall time at a steady-clock reading: SIL stamps its log from the readings it takes for
// its timing anyway, one clock read serving both.
std::int64_t wall_utime_at(Clock::time_point t)
{
    static const std::int64_t wall0 = wall_utime();
    static const Clock::time_point steady0 = Clock::now();
    return wall0 + std::chrono::duration_cast<std::chrono::microseconds>(t - steady0).count();
}

double seconds_since(Clock::time_point t)
{
    return std::chrono::duration<double>(Clock::now() - t).count();
}

double cpu_seconds(const timeval &t)
{
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
}

Clock::duration seconds(double s)
{
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// One step's sensor sample as it goes out: the LCM encoding, or the CAN frame.
struct Sample {
    omnitrack::sensors_t msg;
    std::vector<std::uint8_t> bytes;
    ot_can_frame_t frame{};
};

// One run in lock-step with the firmware. A step whose sample reaches the firmware intact waits
// for its reply. A step whose sample a fault withholds or damages also sends a clock tick and
// waits for the tick's reply (the bridges as the firmware drives them), so the firmware's clock
// keeps to the simulated one whatever the pace. Once the firmware is dead a step sends and waits
// for nothing: it runs free for a control period of wall time. The last two are free-running
// steps: no sample is answered.
class Lockstep
{
  public:
    Lockstep(Simulator &sim, const LockstepOptions &opt, FaultSchedule &faults)
        : sim_(sim), opt_(opt), faults_(faults), lcm_(opt.lcm_url)
    {
    }
    int run();

  private:
    int open();
    int pump(std::int64_t timeout_us);
    int pump_until(Clock::time_point deadline);
    template <class Msg> void publish(const std::string &channel, const Msg &msg, std::int64_t utime = -1);
    void publish_events(const std::vector<FaultEvent> &events);
    enum class Due { kNothing, kSampleReply, kTickReply };
    void make_sample(int k);
    bool transmit(const Sample &s, bool intact);
    bool send_tick(int k);
    bool send_sample(int k, const StepFaults &sf, Due &due);
    int wait_reply(int k);
    int free_run(int k);
    void choose_command(const StepFaults &sf, bool tick);
    int check(int k);
    int fail(int status, const char *fmt, int a, int b);
    void on_bus(const lcm::ReceiveBuffer *rbuf, const std::string &channel);
    void on_reply(const char *suffix, const std::uint8_t *data, unsigned size);
    void to_firmware(sil::In in, const std::uint8_t *data, unsigned size);
    void queue_sensors(const std::uint8_t *data, unsigned size);
    void flush_sensors();
    void take_replies(Clock::time_point received);

    Simulator &sim_;
    const LockstepOptions &opt_;
    FaultSchedule &faults_;
    lcm::LCM lcm_;
    std::unique_ptr<LogWriter> log_;
    std::unique_ptr<CanPort> can_;
    Inbox inbox_;
    CanInbox can_inbox_;
    std::vector<ot_can_frame_t> frames_;
    std::string ch_sensors_, ch_plant_, ch_fault_;
    Sample sample_, previous_;
    bool have_previous_ = false;
    bool step0_sent_ = false; // step 0's sample has gone out once
    // Whether step 0's sample may go out: at once, or once the bench's message is logged, and
    // once the firmware has said what it was built for.
    bool bench_logged() const
    {
        return (!opt_.await_bench || inbox_.bench_seen)
               && (!opt_.expect_facts.set
                   || (inbox_.facts_seen && plan_ready(inbox_.facts, opt_.expect_facts)));
    }
    int refuse_facts();
    Command held_; // the command the bridges apply until another is taken
    DelayLine delay_;
    bool dead_ = false; // firmware_kill: nothing is sent to it or awaited until the end of the run
    int free_run_steps_ = 0;
    int last_free_step_ = -2;      // the free-running step before, if it was k - 1
    Clock::time_point free_until_; // the wall-clock end of the last free-running step
    unsigned ticks_ = 0;           // clock ticks sent: the CAN TICK frame's alive counter
    std::string ch_run_, ch_path_, ch_plan_, ch_actuators_, ch_telemetry_, ch_facts_;
    std::vector<std::vector<std::uint8_t>> queue_; // SIL: the step's sensors messages, in order
    std::size_t queued_ = 0;
    enum class ReplyKind { kActuators, kTelemetry, kFacts };
    struct Reply {
        ReplyKind kind;
        std::vector<std::uint8_t> bytes;
    };
    std::vector<Reply> replies_; // SIL: the firmware's replies to the delivery, in order
    std::size_t replied_ = 0;
    // SIL: time spent in the firmware (its steps alone), in the plant's integration, and in
    // handling the firmware's replies, for the compute bound of `make bench-sil`.
    Clock::duration firmware_time_{}, plant_time_{};
    Clock::time_point integrated_ = Clock::now(); // the end of the last integration
    Clock::duration wait_time_{};                 // in wait_reply and free_run: the firmware and the bus
    bool plant_published_ = false;
};

int Lockstep::fail(int status, const char *fmt, int a, int b)
{
    // Every exit closes the log (the LogFile destructor), so what was recorded stays readable.
    std::fprintf(stderr, fmt, a, b);
    std::fflush(stderr);
    return status;
}

// SIL: what the bus brings is logged and counted as in an LCM run; the bench's RUN and PATH also
// go to the in-process firmware, as they would reach a firmware process on the bus.
void Lockstep::on_bus(const lcm::ReceiveBuffer *rbuf, const std::string &channel)
{
    inbox_.on_message(rbuf, channel);
    if (channel == ch_run_)
        to_firmware(sil::In::kRun, static_cast<const std::uint8_t *>(rbuf->data), rbuf->data_size);
    else if (channel == ch_path_)
        to_firmware(sil::In::kPath, static_cast<const std::uint8_t *>(rbuf->data), rbuf->data_size);
    else if (channel == ch_plan_)
        to_firmware(sil::In::kPlan, static_cast<const std::uint8_t *>(rbuf->data), rbuf->data_size);
    take_replies(Clock::now()); // what the firmware answered to it
}

void Lockstep::to_firmware(sil::In in, const std::uint8_t *data, unsigned size)
{
    if (!dead_)
        (void)sil::deliver(in, data, size);
}

// SIL: a step's samples and ticks wait until the step says which reply it awaits (the firmware
// answers within the delivery), as they would be on the bus in an LCM run.
void Lockstep::queue_sensors(const std::uint8_t *data, unsigned size)
{
    if (queued_ == queue_.size())
        queue_.emplace_back();
    queue_[queued_++].assign(data, data + size);
}

void Lockstep::flush_sensors()
{
    if (queued_ == 0)
        return;
    // What the bus would carry is logged at the delivery's time; the firmware's replies are
    // only copied out during it, and taken (decoded, logged) after it, so that the firmware's
    // own time is the delivery's.
    // The samples are stamped with the time their state was integrated (they leave at once), so
    // that two clock readings a step time the firmware: a reading costs about 2 % of a step.
    const std::int64_t sent = wall_utime_at(integrated_);
    for (std::size_t i = 0; i < queued_; ++i)
        inbox_.record(sent, ch_sensors_, queue_[i].data(), static_cast<unsigned>(queue_[i].size()));
    const auto t1 = Clock::now();
    for (std::size_t i = 0; i < queued_; ++i)
        to_firmware(sil::In::kSensors, queue_[i].data(), static_cast<unsigned>(queue_[i].size()));
    queued_ = 0;
    const auto t2 = Clock::now();
    firmware_time_ += t2 - t1;
    take_replies(t2);
}

void Lockstep::take_replies(Clock::time_point received)
{
    lcm::ReceiveBuffer rb;
    rb.recv_utime = wall_utime_at(received);
    for (std::size_t i = 0; i < replied_; ++i) {
        rb.data = replies_[i].bytes.data();
        rb.data_size = static_cast<std::uint32_t>(replies_[i].bytes.size());
        // The in-process firmware's telemetry is only logged: it did not come over the bus, so
        // no stranger can have sent it, and the plant acts on none of it.
        if (replies_[i].kind == ReplyKind::kActuators)
            inbox_.on_message(&rb, ch_actuators_);
        else if (replies_[i].kind == ReplyKind::kFacts)
            inbox_.on_message(&rb, ch_facts_);
        else
            inbox_.record(rb.recv_utime, ch_telemetry_, rb.data, rb.data_size);
    }
    replied_ = 0;
}

// SIL: the firmware's reply, as the plant would receive it from the bus, taken after the delivery.
void Lockstep::on_reply(const char *suffix, const std::uint8_t *data, unsigned size)
{
    if (replied_ == replies_.size())
        replies_.emplace_back();
    Reply &r = replies_[replied_++];
    r.kind = std::strcmp(suffix, "ACTUATORS") == 0 ? ReplyKind::kActuators
             : std::strcmp(suffix, "FACTS") == 0   ? ReplyKind::kFacts
                                                   : ReplyKind::kTelemetry;
    r.bytes.assign(data, data + size);
}

int Lockstep::open()
{
    if (!lcm_.good()) {
        std::fprintf(stderr, "error: cannot open LCM at %s\n", opt_.lcm_url.c_str());
        return kLcmError;
    }
    if (!opt_.log_path.empty()) {
        // About 700 bytes a step, written by a thread of its own (plant/log_writer.hpp).
        log_ = std::make_unique<LogWriter>(opt_.log_path);
        if (!log_->good()) {
            std::fprintf(stderr, "error: cannot write the log %s\n", opt_.log_path.c_str());
            return kLogError;
        }
    }
    inbox_.actuators_channel = opt_.prefix + "ACTUATORS";
    inbox_.telemetry_channel = opt_.prefix + "TELEMETRY";
    inbox_.run_channel = opt_.prefix + "RUN";
    inbox_.facts_channel = opt_.prefix + "FACTS";
    inbox_.session = static_cast<std::int64_t>(opt_.session);
    inbox_.log = log_.get();
    if (!opt_.can.empty()) {
        std::string err;
        can_ = CanPort::open(opt_.can, opt_.can_log, &err);
        if (!can_) {
            std::fprintf(stderr, "error: %s\n", err.c_str());
            return kCanError;
        }
        can_inbox_.bind(&inbox_, opt_.can_node, sim_.dynamics().params().pwm_period_counts, opt_.prefix);
    }
    // Every channel of the run except the plant's own (docs/interfaces.md).
    lcm::Subscription *sub =
        opt_.sil ? lcm_.subscribe(opt_.prefix + "(ACTUATORS|TELEMETRY|FACTS|RUN|BENCH|PATH|PLAN)",
                                  &Lockstep::on_bus, this)
                 : lcm_.subscribe(opt_.prefix + "(ACTUATORS|TELEMETRY|FACTS|RUN|BENCH|PATH|PLAN)",
                                  &Inbox::on_message, &inbox_);
    sub->setQueueCapacity(1 << 20); // never drop a message the log should hold
    ch_run_ = opt_.prefix + "RUN";
    ch_path_ = opt_.prefix + "PATH";
    ch_plan_ = opt_.prefix + "PLAN";
    ch_actuators_ = opt_.prefix + "ACTUATORS";
    ch_telemetry_ = opt_.prefix + "TELEMETRY";
    ch_facts_ = opt_.prefix + "FACTS";
    if (opt_.sil && !sil::start([this](const char *suffix, const std::uint8_t *data, unsigned size) {
            on_reply(suffix, data, size);
        }))
        return kSilError;
    ch_sensors_ = opt_.prefix + "SENSORS";
    ch_plant_ = opt_.prefix + "PLANT";
    ch_fault_ = opt_.prefix + "FAULT";
    return kOk;
}

// Waits up to timeout_us for LCM or CAN traffic and handles it: >0 handled, 0 quiet, <0 failed.
int Lockstep::pump(std::int64_t timeout_us)
{
    pollfd fds[2] = { { lcm_.getFileno(), POLLIN, 0 }, { can_ ? can_->fd() : -1, POLLIN, 0 } };
    const timespec ts = { static_cast<time_t>(timeout_us / 1000000),
                          static_cast<long>(timeout_us % 1000000) * 1000 };
    const int ready = ::ppoll(fds, can_ ? 2 : 1, &ts, nullptr);
    if (ready <= 0)
        return ready < 0 && errno != EINTR ? -1 : 0;
    if ((fds[0].revents & POLLIN) && lcm_.handle() != 0)
        return -1;
    if (can_ && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
        frames_.clear();
        if (!can_->receive(frames_))
            return -1;
        for (const auto &f : frames_)
            can_inbox_.on_frame(f, sim_.utime());
    }
    return 1;
}

// Handles traffic until the deadline, however much arrives (what is waiting, if it has passed).
int Lockstep::pump_until(Clock::time_point deadline)
{
    if (Clock::now() >= deadline)
        return pump(0) < 0 && !g_stop ? -1 : 0;
    while (!g_stop) {
        const auto left =
            std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now()).count();
        if (left <= 0)
            break;
        if (pump(left) < 0 && !g_stop)
            return -1;
    }
    return 0;
}

// Publishes and logs one of the plant's own messages; the plant does not subscribe to its
// own channels, so the loopback copy costs no dispatch.
template <class Msg> void Lockstep::publish(const std::string &channel, const Msg &msg, std::int64_t utime)
{
    std::uint8_t buf[512];
    const int size = msg.encode(buf, 0, sizeof buf);
    // After the first PLANT (which tells the bench the plant listens) the plant's state goes to
    // the bus every plant_every steps and at the end, in SIL not at all; to the log every step.
    const bool plant = channel == ch_plant_;
    if (!plant || !plant_published_
        || (!opt_.sil
            && (sim_.step_index() % opt_.plant_every == 0
                || sim_.step_index() >= sim_.dynamics().params().steps)))
        lcm_.publish(channel, buf, static_cast<unsigned>(size));
    plant_published_ = plant_published_ || plant;
    inbox_.record(utime >= 0 ? utime : wall_utime(), channel, buf, static_cast<unsigned>(size));
}

void Lockstep::publish_events(const std::vector<FaultEvent> &events)
{
    for (const FaultEvent &e : events) {
        const FaultSpec &f = faults_.specs()[e.index];
        omnitrack::fault_t m;
        m.utime = sim_.utime();
        m.session = inbox_.session;
        m.seq = static_cast<int32_t>(sim_.step_index());
        m.kind = fault_kind_name(f.kind);
        m.active = e.active ? 1 : 0;
        m.wheel = f.message_wheel();
        m.value = f.message_value();
        publish(ch_fault_, m);
        // The bench acts on some (it kills the firmware at firmware_kill's start): also on stdout.
        std::printf("fault %s %d %d\n", m.kind.c_str(), m.active, m.seq);
        std::fflush(stdout);
    }
}

void Lockstep::make_sample(int k)
{
    // The readings are taken every step, sent or not, so the noise streams do not depend on the link.
    const auto counts = faults_.sense(sim_.encoder_readings());
    omnitrack::sensors_t &m = sample_.msg;
    m.utime = sim_.utime();
    m.session = inbox_.session;
    m.seq = k;
    for (int i = 0; i < 3; ++i)
        m.encoder[i] = counts[i];
    if (!can_) {
        sample_.bytes.resize(static_cast<std::size_t>(m.getEncodedSize()));
        m.encode(sample_.bytes.data(), 0, static_cast<int>(sample_.bytes.size()));
        return;
    }
    struct ot_can_sensors_t s = { static_cast<std::uint16_t>(counts[0]),
                                  static_cast<std::uint16_t>(counts[1]),
                                  static_cast<std::uint16_t>(counts[2]), static_cast<std::uint8_t>(k), 0 };
    ot_can_frame_t &f = sample_.frame;
    f.id = ot_can_id(static_cast<std::uint8_t>(opt_.can_node), OT_CAN_SENSORS_FRAME_ID);
    f.len = OT_CAN_SENSORS_LENGTH;
    ot_can_sensors_pack(f.data, &s, sizeof f.data);
    ot_can_e2e_seal_session(&f, static_cast<std::uint32_t>(opt_.session));
}

// Sends one sample as it is; the LCM log holds what the bus carried (for CAN, the frames the
// firmware can take; a damaged frame is in the candump log).
bool Lockstep::transmit(const Sample &s, bool intact)
{
    if (opt_.sil) {
        queue_sensors(s.bytes.data(), static_cast<unsigned>(s.bytes.size())); // logged when delivered
        return true;
    }
    if (!can_) {
        const auto size = static_cast<unsigned>(s.bytes.size());
        lcm_.publish(ch_sensors_, s.bytes.data(), size);
        inbox_.record(wall_utime(), ch_sensors_, s.bytes.data(), size);
        return true;
    }
    if (intact) {
        std::uint8_t buf[128];
        const int size = s.msg.encode(buf, 0, sizeof buf);
        inbox_.record(wall_utime(), ch_sensors_, buf, static_cast<unsigned>(size));
    }
    return can_->send(s.frame);
}

// A clock tick in place of a sample a fault keeps from the firmware, as an MCU's own timer would
// go on counting: the posix board's clock follows the samples' and the ticks' time
// (docs/interfaces.md), so its timeouts fall at the same simulated time at any pace.
bool Lockstep::send_tick(int k)
{
    omnitrack::sensors_t m;
    m.utime = sim_.utime();
    m.session = inbox_.session;
    m.seq = OT_SENSORS_TICK_SEQ;
    for (int i = 0; i < 3; ++i)
        m.encoder[i] = 0; // no readings
    std::uint8_t buf[128];
    const int size = m.encode(buf, 0, sizeof buf);
    if (opt_.sil) {
        queue_sensors(buf, static_cast<unsigned>(size)); // logged when delivered
        return true;
    }
    inbox_.record(wall_utime(), ch_sensors_, buf, static_cast<unsigned>(size));
    if (!can_) {
        lcm_.publish(ch_sensors_, buf, static_cast<unsigned>(size));
        return true;
    }
    // The alive counter counts the ticks, so two ticks far apart are never taken for a repeat.
    ++ticks_;
    struct ot_can_tick_t t = { static_cast<std::uint16_t>(k), static_cast<std::uint8_t>(ticks_ & 0x0Fu), 0 };
    ot_can_frame_t f{};
    f.id = ot_can_id(static_cast<std::uint8_t>(opt_.can_node), OT_CAN_TICK_FRAME_ID);
    f.len = OT_CAN_TICK_LENGTH;
    ot_can_tick_pack(f.data, &t, sizeof f.data);
    ot_can_e2e_seal_session(&f, static_cast<std::uint32_t>(opt_.session));
    return can_->send(f);
}

// Sends step k's sample as the link faults shape it, and a clock tick where none reaches the
// firmware intact. due: the reply the step waits for, if any (none once the firmware is dead).
bool Lockstep::send_sample(int k, const StepFaults &sf, Due &due)
{
    make_sample(k);
    due = Due::kNothing;
    bool ok = true;
    if (k == 0 && !bench_logged()) {
        due = Due::kSampleReply; // wait_reply sends it once the bench's message is in the log
        previous_ = sample_;
        have_previous_ = true;
        return true;
    }
    if (k == 0)
        step0_sent_ = true;
    // A killed firmware reads nothing, and the restarted one is not configured: none is sent, so
    // that a firmware the bench has not stopped yet cannot answer past the kill.
    if (!sf.withhold && !dead_) {
        const Sample *out = &sample_;
        Sample damaged;
        if (sf.corrupt) {
            // LCM: a bit of the type fingerprint, so the message decodes as no type; CAN: of the CRC.
            damaged = sample_;
            const auto flip = static_cast<std::uint8_t>(1u << (sf.corrupt_bit % 8));
            if (!can_)
                damaged.bytes[static_cast<std::size_t>(sf.corrupt_bit / 8)] ^= flip;
            else
                damaged.frame.data[damaged.frame.len - 1] ^= flip;
            out = &damaged;
        }
        ok = transmit(*out, !sf.corrupt);
        if (ok && sf.duplicate)
            ok = transmit(*out, !sf.corrupt);
        // Late, out-of-order delivery of the previous sample, which the firmware must ignore.
        if (ok && sf.reorder && have_previous_)
            ok = transmit(previous_, true);
        if (!sf.corrupt && !dead_)
            due = Due::kSampleReply;
    }
    if (ok && (sf.withhold || sf.corrupt) && !dead_) {
        ok = send_tick(k);
        due = Due::kTickReply;
    }
    previous_ = sample_;
    have_previous_ = true;
    return ok;
}

int Lockstep::check(int k)
{
    if (inbox_.out_of_order)
        return fail(kOutOfOrder, "error: out-of-order command: got seq %d while waiting for %d\n",
                    inbox_.bad_seq, k);
    if (log_ && log_->failed())
        return fail(kLogError, "error: writing the log failed at step %d of %d\n", k,
                    sim_.dynamics().params().steps);
    return kOk;
}

int Lockstep::refuse_facts()
{
    std::fprintf(stderr, "error: the firmware says it was built for %s: refused before its first sample\n",
                 facts_mismatch(inbox_.facts, opt_.expect_facts).c_str());
    std::fflush(stderr);
    return kFactsRefused;
}

int Lockstep::wait_reply(int k)
{
    const int steps = sim_.dynamics().params().steps;
    const double timeout = k == 0 ? opt_.startup_timeout_s : opt_.step_timeout_s;
    if (inbox_.received)
        return kOk; // SIL: answered within the delivery
    const auto sent = Clock::now();
    auto last_send = sent;
    int handled = 0;
    while (!inbox_.received) {
        if (g_stop)
            return fail(kStopped, "error: stopped by a signal at step %d of %d\n", k, steps);
        if (seconds_since(sent) > timeout)
            return fail(kLostCommand, "error: lost the command of step %d: no actuators within %d ms\n", k,
                        static_cast<int>(timeout * 1000));
        // Until the firmware is configured nobody answers; repeat the same readings.
        // In SIL the firmware answers at once: repeated after each bench message, step 0 starts
        // as soon as the firmware can answer it.
        if (k == 0 && opt_.expect_facts.set && inbox_.facts_seen
            && !facts_mismatch(inbox_.facts, opt_.expect_facts).empty())
            return refuse_facts();
        if (k == 0 && bench_logged()
            && (seconds_since(last_send) > opt_.startup_resend_s || (opt_.sil && handled > 0)
                || !step0_sent_)) {
            step0_sent_ = true;
            transmit(sample_, true);
            flush_sensors();
            last_send = Clock::now();
            if (inbox_.received)
                return check(k);
        }
        handled = pump(k == 0 ? 20000 : 200000);
        if (handled < 0 && !g_stop)
            return fail(can_ ? kCanError : kLcmError,
                        can_ ? "error: CAN receive failed at step %d of %d\n"
                             : "error: LCM receive failed at step %d of %d\n",
                        k, steps);
        if (const int status = check(k))
            return status;
    }
    return kOk;
}

int Lockstep::free_run(int k)
{
    const int steps = sim_.dynamics().params().steps;
    const double wall = sim_.dynamics().params().control_period_s / (opt_.pace > 0 ? opt_.pace : 1);
    // Nothing will answer: the step lasts a control period of wall time (over the pace), so that
    // the bench, which kills and restarts the firmware in wall time, sees the window's length.
    // A stretch keeps to one schedule: the time spent outside the pump (integrating, publishing,
    // waiting for the CPU) does not add up.
    free_until_ = (last_free_step_ == k - 1 ? free_until_ : Clock::now()) + seconds(wall);
    last_free_step_ = k;
    if (pump_until(free_until_) < 0)
        return fail(can_ ? kCanError : kLcmError,
                    can_ ? "error: CAN receive failed at step %d of %d\n"
                         : "error: LCM receive failed at step %d of %d\n",
                    k, steps);
    if (g_stop)
        return fail(kStopped, "error: stopped by a signal at step %d of %d\n", k, steps);
    return check(k);
}

// The command of this step's integration: the sample's reply (through the delay line), the
// tick's reply, or the one held; an unsolicited command replaces whichever came before it.
void Lockstep::choose_command(const StepFaults &sf, bool tick)
{
    const bool pending = inbox_.unsolicited_pending;
    const bool last = pending && inbox_.unsolicited_after_reply;
    if (pending && !last)
        held_ = inbox_.unsolicited;
    Command c;
    if (inbox_.received && tick)
        held_ = inbox_.command;
    else if (inbox_.received && delay_.process(sf.delay_steps, inbox_.command, c))
        held_ = c;
    if (last)
        held_ = inbox_.unsolicited;
    inbox_.unsolicited_pending = false;
}

int Lockstep::run()
{
    std::signal(SIGTERM, on_signal);
    std::signal(SIGINT, on_signal);
    if (const int status = open())
        return status;
    const int steps = sim_.dynamics().params().steps;
    const double period = sim_.dynamics().params().control_period_s;
    omnitrack::plant_state_t plant_msg;
    auto stepping = Clock::now();
    fill_plant_state(sim_, inbox_.session, plant_msg);
    publish(ch_plant_, plant_msg);
    StepFaults sf;
    std::vector<FaultEvent> events;
    Conditions conditions = sim_.dynamics().conditions();
    for (int k = 0; k < steps; ++k) {
        events.clear();
        faults_.enter(k, sim_.utime(), sf, events);
        if (!events.empty())
            publish_events(events);
        inbox_.expected = k;
        inbox_.received = false;
        inbox_.sim_utime = sim_.utime();
        if (sf.kill) {
            // The bench kills the firmware here: a reset MCU's outputs are off until it commands again.
            dead_ = true;
            held_ = Command{};
        }
        inbox_.tick_utime = sim_.utime();
        Due due = Due::kNothing;
        if (!send_sample(k, sf, due))
            return fail(kCanError, "error: CAN send failed at step %d of %d\n", k, steps);
        inbox_.awaiting = due == Due::kSampleReply;
        inbox_.awaiting_tick = due == Due::kTickReply;
        flush_sensors();
        if (due != Due::kSampleReply)
            ++free_run_steps_;
        // SIL: the reply came within the delivery, and no clock is read for a wait
        const auto waiting = opt_.sil ? Clock::time_point{} : Clock::now();
        if (const int status = due == Due::kNothing ? free_run(k) : wait_reply(k))
            return status;
        if (!opt_.sil)
            wait_time_ += Clock::now() - waiting;
        // SIL: the reply came within the delivery, so the step did not wait on the bus; the bus is
        // still read every 64 steps, so what others send on it is logged and counted in its time.
        if (opt_.sil && (k % 64) == 63 && pump(0) < 0 && !g_stop)
            return fail(kLcmError, "error: LCM receive failed at step %d of %d\n", k, steps);
        if (k == 0) {
            // Stepping (and pacing) starts once the firmware has answered step 0.
            stepping = Clock::now();
            std::printf("started\n");
            std::fflush(stdout);
        }
        choose_command(sf, due == Due::kTickReply);
        if (!(sf.conditions == conditions)) {
            conditions = sf.conditions;
            sim_.set_conditions(conditions);
        }
        const auto integrating = Clock::now();
        sim_.step(sim_.applied_input(held_));
        const auto integrated = integrated_ = Clock::now();
        plant_time_ += integrated - integrating;
        if (log_ && log_->failed())
            return fail(kLogError, "error: writing the log failed at step %d of %d\n", k, steps);
        const std::string why = sim_.divergence();
        if (!why.empty()) {
            std::fprintf(stderr, "error: the plant diverged at step %d: %s\n", k, why.c_str());
            return kDiverged;
        }
        fill_plant_state(sim_, inbox_.session, plant_msg);
        publish(ch_plant_, plant_msg, opt_.sil ? wall_utime_at(integrated) : -1);
        if (k + 1 < steps && opt_.pace > 0)
            std::this_thread::sleep_until(stepping + seconds((k + 1) * period / opt_.pace));
        if (opt_.progress_every > 0 && (k + 1) % opt_.progress_every == 0) {
            if (log_)
                log_->flush();
            std::printf("progress %d %d\n", k + 1, steps);
            std::fflush(stdout);
        }
    }
    const double loop_s = seconds_since(stepping);
    rusage process{}, loop_thread{};
    (void)getrusage(RUSAGE_SELF, &process);
    (void)getrusage(RUSAGE_THREAD, &loop_thread);
    // A window still open when the run ends is closed at the last plant state.
    events.clear();
    faults_.close(events);
    publish_events(events);
    inbox_.expected = steps;
    inbox_.awaiting = inbox_.awaiting_tick = false;
    inbox_.sim_utime = sim_.utime();
    // Tell the bench the last step is done; its stop command belongs in the log, so wait for it.
    std::printf("stepped %d\n", steps);
    std::fflush(stdout);
    const auto stop_deadline = Clock::now() + seconds(opt_.stop_wait_s);
    while (!g_stop && !inbox_.stop_seen && Clock::now() < stop_deadline)
        pump(20000);
    // The last telemetry and our own last messages are still in flight: log until the run's
    // own traffic has been quiet for drain_s. Another session's does not keep the run open,
    // nor, beyond drain_cap_s, a flood of this session's.
    const auto cap = Clock::now() + seconds(opt_.drain_cap_s);
    auto quiet_since = Clock::now();
    auto own = inbox_.own;
    while (!g_stop) {
        const auto until = std::min(quiet_since + seconds(opt_.drain_s), cap);
        const auto left = std::chrono::duration_cast<std::chrono::microseconds>(until - Clock::now()).count();
        if (left <= 0 || pump(left) < 0)
            break;
        if (inbox_.own != own) {
            own = inbox_.own;
            quiet_since = Clock::now();
        }
    }
    if (can_)
        can_inbox_.flush();
    if (opt_.sil)
        sil::stop();
    // Where the loop's time went (make bench-hil): the integration, the waits for the replies
    // (the firmware's step and the bus), and the process's CPU time and sleeps, all threads'
    // (LCM's receive thread, the log's) and the loop's own.
    char usage_json[400];
    std::snprintf(
        usage_json, sizeof usage_json,
        ", \"loop\": {\"integrate_s\": %.6f, \"wait_s\": %.6f, \"user_s\": %.6f, \"system_s\": %.6f, "
        "\"sleeps\": %ld, \"loop_sleeps\": %ld, \"preempted\": %ld}",
        std::chrono::duration<double>(plant_time_).count(), std::chrono::duration<double>(wait_time_).count(),
        cpu_seconds(process.ru_utime), cpu_seconds(process.ru_stime), process.ru_nvcsw, loop_thread.ru_nvcsw,
        process.ru_nivcsw);
    char sil_json[160] = "";
    if (opt_.sil)
        std::snprintf(sil_json, sizeof sil_json, ", \"sil\": {\"firmware_s\": %.6f, \"plant_s\": %.6f}",
                      std::chrono::duration<double>(firmware_time_).count(),
                      std::chrono::duration<double>(plant_time_).count());
    if (inbox_.malformed > 0)
        std::fprintf(stderr, "plant: %d messages refused before decoding (size or length fields)\n",
                     inbox_.malformed);
    std::printf(
        "result {\"steps\": %d, \"stale_commands\": %d, \"wall_s\": %.6f, "
        "\"energy_electrical_j\": %.17g, \"can_refused\": %d, \"foreign\": %d, \"malformed\": %d, "
        "\"conflicts\": %d, \"safe_commands\": %d, \"first_safe_utime\": %lld, \"free_run_steps\": %d, "
        "\"faults\": %s%s%s}\n",
        steps, inbox_.stale, loop_s, sim_.state()(9 + kElectrical), can_inbox_.refused,
        inbox_.foreign + can_inbox_.foreign, // LCM messages and CAN frames of no or another session
        inbox_.malformed, inbox_.conflicts, inbox_.safe_commands,
        static_cast<long long>(inbox_.first_safe_utime), free_run_steps_, faults_.result_json().c_str(),
        usage_json, sil_json);
    std::fflush(stdout);
    if (log_ && !log_->close())
        return fail(kLogError, "error: writing the log failed at its end (step %d of %d)\n", steps, steps);
    return kOk;
}

} // namespace

int run_lockstep(Simulator &sim, const LockstepOptions &opt, FaultSchedule &faults)
{
    Lockstep run(sim, opt, faults);
    return run.run();
}

} // namespace plant

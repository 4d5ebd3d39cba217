#include <cstdio>
#include "plant/inbox.hpp"

#include <chrono>
#include <cmath>
#include <limits>

#include "omnitrack/actuators_t.hpp"
#include "omnitrack/bench_info_t.hpp"
#include "omnitrack/firmware_facts_t.hpp"
#include "omnitrack/path_t.hpp"
#include "omnitrack/plan_t.hpp"
#include "omnitrack/run_control_t.hpp"
#include "omnitrack/telemetry_t.hpp"
#include "ot_lcm_check.h"
#include "ot_protocol.h"

extern "C" {
#include "ot_can.h"
#include "ot_can_e2e.h"
}

namespace plant
{

bool same_command(const Command &a, const Command &b)
{
    return a.duty_q20 == b.duty_q20 && a.pwm_compare == b.pwm_compare && a.direction == b.direction
           && a.counts_given == b.counts_given && a.compare_counts == b.compare_counts;
}

void CommandHistory::put(std::int64_t seq, const Command &c)
{
    Entry &e = ring_[static_cast<std::size_t>(seq & 0xFF)];
    e.seq = seq;
    e.command = c;
}

const Command *CommandHistory::find(std::int64_t seq) const
{
    if (seq < 0)
        return nullptr;
    const Entry &e = ring_[static_cast<std::size_t>(seq & 0xFF)];
    return e.seq == seq ? &e.command : nullptr;
}

const Command *CommandHistory::find_low(std::uint8_t low, std::int64_t upto) const
{
    const Entry &e = ring_[low];
    return e.seq >= 0 && e.seq <= upto && e.seq > upto - 256 ? &e.command : nullptr;
}

void Inbox::record(std::int64_t utime, const std::string &channel, const void *data, unsigned size)
{
    if (log)
        log->record(utime, channel, data, size);
}

void Inbox::offer(std::int64_t seq, const Command &c)
{
    if (seq == expected && !received) {
        command = c;
        received = true;
        history.put(seq, c);
        return;
    }
    if (seq > expected) {
        out_of_order = true;
        bad_seq = static_cast<int>(seq);
        return;
    }
    // The first command of a step is the one applied; a different second one is another sender's.
    const Command *first = history.find(seq);
    if (first && !same_command(*first, c))
        ++conflicts;
    else
        ++stale;
}

void Inbox::offer_unsolicited(const Command &c, bool matches_tick)
{
    if (awaiting_tick && !received && matches_tick) {
        command = c; // the bridges as the firmware drives them, for this period
        received = true;
        return;
    }
    unsolicited = c;
    unsolicited_pending = true;
    unsolicited_after_reply = received;
}

void Inbox::count_safe(std::int64_t utime)
{
    ++safe_commands;
    if (first_safe_utime < 0)
        first_safe_utime = utime;
}

namespace
{

// Every message type of the run carries the session; one that does not decode is only logged.
template <class Msg> bool decode(const lcm::ReceiveBuffer *rbuf, Msg &m)
{
    return m.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) >= 0;
}

} // namespace

template <class Msg> bool Inbox::ours(const lcm::ReceiveBuffer *rbuf, Msg &m)
{
    // lcm-gen's decoder trusts the lengths inside a message (a count of 2^31-1 wraps its bounds
    // check): anyone on the bus could crash the plant with one packet, before any session check.
    if (!ot_lcm_check(&m, rbuf->data, rbuf->data_size)) {
        ++malformed;
        return false;
    }
    if (!decode(rbuf, m))
        return false;
    if (m.session != session) {
        ++foreign;
        return false;
    }
    ++own;
    return true;
}

void Inbox::on_message(const lcm::ReceiveBuffer *rbuf, const std::string &channel)
{
    // Logged before anything is decided: what was refused is evidence too.
    record(rbuf->recv_utime, channel, rbuf->data, rbuf->data_size);
    if (channel == actuators_channel) {
        omnitrack::actuators_t msg;
        if (!ours(rbuf, msg))
            return;
        Command c;
        for (int i = 0; i < 3; ++i) {
            c.duty_q20[i] = msg.duty_q20[i];
            c.pwm_compare[i] = msg.pwm_compare[i];
            c.direction[i] = msg.direction[i];
        }
        if (msg.seq == OT_ACTUATORS_UNSOLICITED_SEQ) {
            // A tick's reply carries the tick's time; the supervisor's trip, the time it reached.
            offer_unsolicited(c, msg.utime == tick_utime);
            if (msg.status & OT_STATUS_FAILSAFE)
                count_safe(sim_utime);
        } else {
            offer(msg.seq, c);
        }
    } else if (channel == telemetry_channel) {
        omnitrack::telemetry_t msg;
        if (ours(rbuf, msg) && msg.seq > expected)
            ++conflicts; // telemetry of a step whose sample was never sent: forged
    } else if (channel == run_channel) {
        omnitrack::run_control_t msg;
        if (ours(rbuf, msg) && msg.command == OT_CMD_STOP)
            stop_seen = true;
    } else if (channel == facts_channel) {
        omnitrack::firmware_facts_t msg;
        if (ours(rbuf, msg)) {
            facts.board = msg.board;
            facts.board_id = static_cast<std::uint32_t>(msg.board_id);
            facts.pwm_period_counts = msg.pwm_period_counts;
            facts.control_period_us = msg.control_period_us;
            facts.robot_sha256 = msg.robot_sha256;
            facts.plan_knots = msg.plan_knots;
            facts.plan_crc32 = static_cast<std::uint32_t>(msg.plan_crc32);
            facts_seen = true;
        }
    } else if (channel.size() > 5 && channel.compare(channel.size() - 5, 5, "BENCH") == 0) {
        omnitrack::bench_info_t msg;
        if (ours(rbuf, msg))
            bench_seen = true;
    } else if (channel.size() > 4 && channel.compare(channel.size() - 4, 4, "PLAN") == 0) {
        omnitrack::plan_t msg;
        ours(rbuf, msg);
    } else {
        omnitrack::path_t msg;
        ours(rbuf, msg);
    }
}

CanInbox::CanInbox()
{
    clear_slow();
}

void CanInbox::bind(Inbox *inbox, int node, double period, const std::string &prefix)
{
    inbox_ = inbox;
    node_ = node;
    period_ = period;
    ch_actuators_ = prefix + "ACTUATORS";
    ch_telemetry_ = prefix + "TELEMETRY";
    ch_facts_ = prefix + "FACTS";
}

void CanInbox::clear_slow()
{
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < 3; ++i)
        x_d_[i] = x_est_[i] = u_[i] = nan;
    slow_ = clock_ = false;
}

template <class Msg> void CanInbox::record(const std::string &channel, const Msg &m)
{
    std::uint8_t buf[1024];
    const int size = m.encode(buf, 0, sizeof buf);
    inbox_->record(std::chrono::duration_cast<std::chrono::microseconds>(
                       std::chrono::system_clock::now().time_since_epoch())
                       .count(),
                   channel, buf, static_cast<unsigned>(size));
}

namespace
{

omnitrack::actuators_t actuators_of(std::int64_t utime, std::int64_t session, int seq, const Command &c,
                                    int status)
{
    omnitrack::actuators_t a;
    a.utime = utime;
    a.session = session;
    a.seq = seq;
    for (int i = 0; i < 3; ++i) {
        a.duty_q20[i] = c.duty_q20[i];
        a.pwm_compare[i] = c.pwm_compare[i];
        a.direction[i] = c.direction[i];
    }
    a.status = status;
    return a;
}

} // namespace

void CanInbox::on_bridges(const ot_can_frame_t &f, std::int64_t utime)
{
    struct ot_can_bridges_t b;
    ot_can_bridges_unpack(&b, f.data, f.len);
    const std::int32_t counts[3] = { b.compare0, b.compare1, b.compare2 };
    const std::int8_t dir[3] = { b.direction0, b.direction1, b.direction2 };
    Command cmd;
    cmd.counts_given = true;
    for (int i = 0; i < 3; ++i) {
        cmd.compare_counts[i] = counts[i];
        cmd.pwm_compare[i] = std::min<std::int32_t>(counts[i], static_cast<std::int32_t>(period_));
        cmd.direction[i] = dir[i];
        // the duty as the bridges apply it: the firmware's own is not on the bus
        cmd.duty_q20[i] = static_cast<std::int32_t>(std::llround(dir[i] * counts[i] * 1048576.0 / period_));
    }
    const int expected = inbox_->expected;
    const auto low = static_cast<std::uint8_t>(expected);
    // Step 0xFF is the low byte of OT_ACTUATORS_UNSOLICITED_SEQ, unless it is the awaited step's;
    // it carries no time, so the first one while a tick is awaited is the tick's reply.
    if (b.step == 0xFF && !(inbox_->awaiting && !inbox_->received && low == 0xFF)) {
        inbox_->offer_unsolicited(cmd, true);
        unsolicited_act_ = { utime, OT_ACTUATORS_UNSOLICITED_SEQ, cmd };
        unsolicited_pending_ = true;
        return;
    }
    if (!inbox_->received && b.step == low) {
        inbox_->command = cmd;
        inbox_->received = true;
        inbox_->history.put(expected, cmd);
        act_ = { utime, expected, cmd };
        pending_ = true;
        return;
    }
    if (const Command *first = inbox_->history.find_low(b.step, expected)) {
        if (same_command(*first, cmd))
            ++inbox_->stale;
        else
            ++inbox_->conflicts;
    } else if (b.step == static_cast<std::uint8_t>(expected - 1)) {
        ++inbox_->stale;
    } else {
        inbox_->out_of_order = true;
        inbox_->bad_seq = (expected & ~0xFF) | b.step;
    }
}

void CanInbox::on_tel_step(const ot_can_frame_t &f)
{
    if (!pending_)
        return;
    struct ot_can_tel_step_t s;
    ot_can_tel_step_unpack(&s, f.data, f.len);
    record(ch_actuators_, actuators_of(act_.utime, inbox_->session, act_.seq, act_.command, s.status));
    omnitrack::telemetry_t t;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const bool slow = slow_;
    t.utime = act_.utime;
    t.session = inbox_->session;
    t.seq = act_.seq;
    const std::int16_t uh[3] = { s.u_h0, s.u_h1, s.u_h2 };
    for (int i = 0; i < 3; ++i) {
        t.x_d[i] = slow ? x_d_[i] : nan;
        t.x_est[i] = slow ? x_est_[i] : nan;
        t.u[i] = slow ? u_[i] : nan;
        t.v_d[i] = t.a_d[i] = t.v_est[i] = nan;
        t.u_h[i] = uh[i] / 1024.0; // Q1.10
        t.duty[i] = act_.command.direction[i] * act_.command.compare_counts[i] / period_;
        t.e[i] = slow ? x_d_[i] - x_est_[i] : nan;
    }
    if (slow)
        t.e[2] = std::remainder(t.e[2], 2.0 * M_PI);
    t.time_lag = clock_ ? lag_s_ : nan;
    t.status = s.status;
    record(ch_telemetry_, t);
    pending_ = false;
    clear_slow();
}

void CanInbox::flush_unsolicited(std::uint32_t status)
{
    if (!unsolicited_pending_)
        return;
    const Act &a = unsolicited_act_;
    record(ch_actuators_, actuators_of(a.utime, inbox_->session, a.seq, a.command, static_cast<int>(status)));
    if (status & OT_STATUS_FAILSAFE)
        inbox_->count_safe(a.utime);
    unsolicited_pending_ = false;
}

void CanInbox::on_heartbeat(const ot_can_frame_t &f)
{
    // A trip's BRIDGES is followed at once by a HEARTBEAT (state 4) whose status says why.
    struct ot_can_heartbeat_t h;
    ot_can_heartbeat_unpack(&h, f.data, f.len);
    last_status_ = h.status;
    flush_unsolicited(h.status);
}

// FACTS_C completes the FACTS_A and FACTS_B before it: the firmware's facts, logged as
// firmware_facts_t.
void CanInbox::on_facts(const ot_can_frame_t &f)
{
    const std::uint16_t cmd = ot_can_cmd_of(f.id);
    if (cmd == OT_CAN_FACTS_A_FRAME_ID) {
        struct ot_can_facts_a_t a;
        ot_can_facts_a_unpack(&a, f.data, f.len);
        board_id_ = a.board_id;
        pwm_period_ = a.pwm_period;
        facts_a_ = true;
        facts_b_ = false;
        return;
    }
    if (cmd == OT_CAN_FACTS_B_FRAME_ID) {
        struct ot_can_facts_b_t b;
        ot_can_facts_b_unpack(&b, f.data, f.len);
        control_period_ = b.control_period;
        sha32_ = b.robot_sha32;
        facts_b_ = facts_a_;
        return;
    }
    if (!facts_b_)
        return;
    facts_a_ = facts_b_ = false;
    struct ot_can_facts_c_t c;
    ot_can_facts_c_unpack(&c, f.data, f.len);
    char sha[9];
    std::snprintf(sha, sizeof sha, "%08x", static_cast<unsigned>(sha32_));
    FirmwareFacts &got = inbox_->facts;
    got.board.clear();
    got.board_id = board_id_;
    got.pwm_period_counts = pwm_period_;
    got.control_period_us = control_period_;
    got.robot_sha256 = sha;
    got.plan_knots = c.plan_knots == 0xFFFFu ? -1 : static_cast<long>(c.plan_knots);
    got.plan_crc32 = c.plan_crc;
    inbox_->facts_seen = true;
    omnitrack::firmware_facts_t m;
    m.utime = inbox_->sim_utime;
    m.session = inbox_->session;
    m.board = "";
    m.board_id = static_cast<std::int32_t>(board_id_);
    m.pwm_period_counts = static_cast<std::int32_t>(pwm_period_);
    m.control_period_us = static_cast<std::int32_t>(control_period_);
    m.robot_sha256 = sha;
    m.plan_knots = static_cast<std::int32_t>(got.plan_knots);
    m.plan_crc32 = got.plan_crc32;
    record(ch_facts_, m);
}

void CanInbox::flush()
{
    flush_unsolicited(last_status_);
}

void CanInbox::on_frame(const ot_can_frame_t &f, std::int64_t utime)
{
    if (ot_can_node_of(f.id) != node_ || f.len != 8)
        return; // the bench's frames and other nodes' are in the candump log only
    const std::uint16_t cmd = ot_can_cmd_of(f.id);
    const bool telemetry = cmd == OT_CAN_TEL_STEP_FRAME_ID || cmd == OT_CAN_TEL_DESIRED_FRAME_ID
                           || cmd == OT_CAN_TEL_ESTIMATE_FRAME_ID || cmd == OT_CAN_TEL_U_FRAME_ID
                           || cmd == OT_CAN_TEL_CLOCK_FRAME_ID || cmd == OT_CAN_FACTS_A_FRAME_ID
                           || cmd == OT_CAN_FACTS_B_FRAME_ID || cmd == OT_CAN_FACTS_C_FRAME_ID;
    if (cmd == OT_CAN_BRIDGES_FRAME_ID || cmd == OT_CAN_HEARTBEAT_FRAME_ID || telemetry) {
        // The run's session is folded into the CRC: another run's frame fails here, and so
        // does one from a sender that has no session.
        if (!ot_can_e2e_intact_session(&f, static_cast<std::uint32_t>(inbox_->session))) {
            ++refused;
            ++foreign;
            return;
        }
    }
    if (telemetry) {
        // the telemetry's alive counter, bits 52-55 of every TEL_* frame (hil/msg/omnitrack.dbc):
        // a repeat is a replayed frame
        const auto counter = static_cast<std::uint8_t>((f.data[6] >> 4) & 0x0Fu);
        if (tel_counter_ >= 0 && !ot_can_counter_fresh(static_cast<std::uint8_t>(tel_counter_), counter)) {
            ++refused;
            ++foreign;
            return;
        }
        tel_counter_ = counter;
    }
    ++inbox_->own;
    if (cmd != OT_CAN_HEARTBEAT_FRAME_ID)
        flush_unsolicited(last_status_);
    if (cmd == OT_CAN_FACTS_A_FRAME_ID || cmd == OT_CAN_FACTS_B_FRAME_ID || cmd == OT_CAN_FACTS_C_FRAME_ID) {
        on_facts(f);
    } else if (cmd == OT_CAN_BRIDGES_FRAME_ID) {
        on_bridges(f, utime);
    } else if (cmd == OT_CAN_HEARTBEAT_FRAME_ID) {
        on_heartbeat(f);
    } else if (cmd == OT_CAN_TEL_STEP_FRAME_ID) {
        on_tel_step(f);
    } else if (cmd == OT_CAN_TEL_DESIRED_FRAME_ID || cmd == OT_CAN_TEL_ESTIMATE_FRAME_ID) {
        struct ot_can_tel_desired_t p;
        ot_can_tel_desired_unpack(&p, f.data, f.len);
        double *dst = cmd == OT_CAN_TEL_DESIRED_FRAME_ID ? x_d_ : x_est_;
        dst[0] = p.x / 16384.0; // Q3.14
        dst[1] = p.y / 16384.0;
        dst[2] = p.th / 4096.0; // Q3.12
    } else if (cmd == OT_CAN_TEL_U_FRAME_ID) {
        struct ot_can_tel_u_t m;
        ot_can_tel_u_unpack(&m, f.data, f.len);
        u_[0] = m.u0 / 2048.0;
        u_[1] = m.u1 / 2048.0;
        u_[2] = m.u2 / 2048.0;
        slow_ = pending_;
    } else if (cmd == OT_CAN_TEL_CLOCK_FRAME_ID) {
        struct ot_can_tel_clock_t c;
        ot_can_tel_clock_unpack(&c, f.data, f.len);
        lag_s_ = static_cast<double>(c.lag) * 1e-6; // as the LCM codec scales path_lag_us
        clock_ = pending_;
    }
}

} // namespace plant

// What reaches the plant during a lock-step run. Every message of the run's prefix is logged
// (the log is the evidence); the awaited command (a sample's reply, or a clock tick's) is
// taken; a repeat is stale, a second sender's different command for a step a conflict,
// another session's message foreign, a message whose shape is wrong malformed (never decoded),
// and an unsolicited command of the firmware is held at once.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include <lcm/lcm-cpp.hpp>

#include "plant/facts.hpp"
#include "plant/log_writer.hpp"
#include "plant/simulator.hpp"

extern "C" {
#include "ot_can_frame.h"
}

namespace plant
{

// Duty, compare and direction (and, over CAN, the compare counts) are the same.
bool same_command(const Command &a, const Command &b);

// The command taken for each of the last 256 steps, so that a later one for the same step is
// told from a repeat.
class CommandHistory
{
  public:
    void put(std::int64_t seq, const Command &c);
    const Command *find(std::int64_t seq) const;
    // CAN carries the low byte of the step: the latest step before `upto` (within 256) with it.
    const Command *find_low(std::uint8_t low, std::int64_t upto) const;

  private:
    struct Entry {
        std::int64_t seq = -1;
        Command command;
    };
    std::array<Entry, 256> ring_{};
};

struct Inbox {
    std::string actuators_channel, telemetry_channel, run_channel, facts_channel;
    std::int64_t session = 0;
    std::int64_t sim_utime = 0; // simulated time now, for first_safe_utime
    bool stop_seen = false;     // the bench's stop command, which ends the run's log
    bool bench_seen = false;    // the bench's bench_info_t of the run's session
    bool facts_seen = false;    // the firmware's facts of the run's session (the last in `facts`)
    FirmwareFacts facts;
    LogWriter *log = nullptr;

    int expected = 0;           // the step being waited for (or free-running)
    bool awaiting = false;      // a reply to the sample of `expected` is due
    bool awaiting_tick = false; // a reply to the clock tick of `expected` is due
    std::int64_t tick_utime = 0;
    bool received = false; // the command of `expected` (its sample's or its tick's) arrived
    bool out_of_order = false;
    int bad_seq = 0;
    Command command; // the command of `expected`, once received
    bool unsolicited_pending = false;
    bool unsolicited_after_reply = false; // it came after the command of `expected`
    Command unsolicited;                  // a command that answers nothing awaited, not yet held

    int stale = 0;         // repeats of a command already taken
    int conflicts = 0;     // a different command for a step already answered, or telemetry from the future
    int foreign = 0;       // messages of another session
    int malformed = 0;     // messages refused before decoding: wrong size or length fields
    int safe_commands = 0; // seq -1 commands in the supervisor's safe state
    std::int64_t first_safe_utime = -1;
    std::uint64_t own = 0; // messages (or CAN frames) of the run's session: its traffic
    CommandHistory history;

    void record(std::int64_t utime, const std::string &channel, const void *data, unsigned size);
    void on_message(const lcm::ReceiveBuffer *rbuf, const std::string &channel);
    // A command for step seq arrived (LCM): taken, stale, a conflict, or out of order.
    void offer(std::int64_t seq, const Command &c);
    // A command with seq -1: the reply to the awaited clock tick if it matches it (by its time,
    // where the link carries one), else unsolicited, held from the next integration on.
    void offer_unsolicited(const Command &c, bool matches_tick);
    // A seq -1 command was in the safe state (OT_STATUS_FAILSAFE); it came at simulated utime.
    void count_safe(std::int64_t utime);

  private:
    // Decodes a message once its shape is checked; false (counted malformed or foreign) if it
    // is not well-formed or another session's.
    template <class Msg> bool ours(const lcm::ReceiveBuffer *rbuf, Msg &m);
};

// A CAN run's frames from the firmware: BRIDGES is the awaited command; TEL_STEP, which follows
// it, completes the step's ACTUATORS and TELEMETRY for the log, decoded to the LCM run's channels.
// Slow telemetry (TEL_DESIRED, TEL_ESTIMATE, TEL_U, TEL_CLOCK) fills those fields on the steps it covers;
// the others are NaN, since the bus does not carry them at full rate.
class CanInbox
{
  public:
    CanInbox();
    void bind(Inbox *inbox, int node, double period, const std::string &prefix);
    void on_frame(const ot_can_frame_t &f, std::int64_t utime);
    // A seq -1 command not logged yet is logged with the last status the firmware reported.
    void flush();
    int refused = 0; // frames from the firmware with a bad length or CRC (another session's fail it)
    int foreign = 0; // of them, the node's frames whose CRC fails under the session, or whose
                     // telemetry counter is not fresh: a sender without the session

  private:
    template <class Msg> void record(const std::string &channel, const Msg &m);
    void on_bridges(const ot_can_frame_t &f, std::int64_t utime);
    void on_tel_step(const ot_can_frame_t &f);
    void on_heartbeat(const ot_can_frame_t &f);
    void on_facts(const ot_can_frame_t &f);
    void flush_unsolicited(std::uint32_t status);
    void clear_slow();

    Inbox *inbox_ = nullptr;
    int node_ = 1;
    double period_ = 4096.0;
    std::string ch_actuators_, ch_telemetry_, ch_facts_;
    // FACTS_A and FACTS_B, which FACTS_C completes
    bool facts_a_ = false, facts_b_ = false;
    std::uint32_t board_id_ = 0, sha32_ = 0;
    long pwm_period_ = 0, control_period_ = 0;
    bool pending_ = false; // a step's BRIDGES waits for its TEL_STEP
    // BRIDGES with step 0xFF (seq -1) carries no status: it is logged with the HEARTBEAT that
    // follows a trip, or else with the status of the last one.
    bool unsolicited_pending_ = false;
    std::uint32_t last_status_ = 0;
    struct Act {
        std::int64_t utime = 0;
        int seq = 0;
        Command command;
    } act_, unsolicited_act_;
    // The slow frames describe the step whose TEL_STEP follows them, after its BRIDGES.
    bool slow_ = false;  // TEL_U came for the pending step
    bool clock_ = false; // TEL_CLOCK came for it
    double lag_s_ = 0.0; // TEL_CLOCK's lag of the path clock
    double x_d_[3], x_est_[3], u_[3];
    int tel_counter_ = -1; // the last accepted telemetry frame's alive counter; -1: none yet
};

} // namespace plant

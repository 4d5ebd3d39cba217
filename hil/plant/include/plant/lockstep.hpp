// The plant as an LCM (or CAN) process in lock-step with the firmware (docs/interfaces.md, "One run, step by step"):
// publish the sensors of step k, wait for the command of step k, integrate one period.
// It also records every message of the run's prefix to an LCM log: it receives them all
// anyway, and one process fewer on the bus is what keeps lock-step fast.
#pragma once

#include <cstdint>
#include <string>

#include "plant/facts.hpp"
#include "plant/faults.hpp"
#include "plant/simulator.hpp"

namespace plant
{

struct LockstepOptions {
    std::string lcm_url;
    std::string prefix;
    // Simulated time per wall-clock time: 0 as fast as lock-step allows, 1 real time (a real
    // MCU), N N times real time.
    int pace = 0;
    std::uint64_t session = 0;       // stamped on what the plant sends; other sessions' messages are foreign
    double step_timeout_s = 5.0;     // no command within this after the sensors: the step is lost
    double startup_timeout_s = 30.0; // for the first command, while the firmware configures
    double startup_resend_s = 0.1;   // the sensors of step 0 are repeated until answered
    int progress_every = 1000;       // steps between progress lines on stdout
    // PLANT goes to the bus every this many steps, and the first and the last: no process reads it
    // during a run but a viewer, and each message wakes every process on the bus. The log holds all.
    int plant_every = 10;
    std::string log_path;     // LCM event log of the run; empty: none
    double drain_s = 0.05;    // after the last step, log until the run's traffic is quiet this long
    double drain_cap_s = 1.0; // but no longer than this: a flood must not keep the run open
    double stop_wait_s = 2.0; // after the last step, wait this long for the bench's stop command
    // A CAN run: the firmware's commands come over CAN (hil/msg/omnitrack.dbc), not LCM; the
    // bench's own messages still arrive over LCM and the log holds the same channels.
    std::string can;     // "slcan:127.0.0.1:PORT" or "socketcan:IFACE"; empty: LCM
    std::string can_log; // candump log of every frame; empty: none
    int can_node = 1;    // the controller's node id
    // SIL: the firmware runs in this process (plant/sil.hpp), started by run_lockstep with
    // sil::begin and sil::option already applied; the bench's messages still arrive over LCM.
    bool sil = false;
    // Step 0's sample goes out only once the bench's bench_info_t of the run is logged: a log
    // must hold it before its first step (a datagram lost to a flood is sent again).
    bool await_bench = false;
    // And once the firmware's facts (its answer to the configuration) are those expected; a
    // firmware that says otherwise is refused (kFactsRefused) before its first sample.
    ExpectedFacts expect_facts;
};

// Exit statuses of the plant process; the bench maps them to one-line causes.
enum Status {
    kOk = 0,
    kUsage = 2,
    kLcmError = 3,
    kLostCommand = 4,
    kOutOfOrder = 5,
    kDiverged = 6,
    kStopped = 7, // SIGTERM or SIGINT: the log is closed cleanly first
    kLogError = 8,
    kCanError = 9,
    kSilError = 10,     // the in-process firmware did not start
    kFactsRefused = 11, // the firmware is not built for the board and design the bench was given
};

// Runs all steps with the faults' schedule; prints progress and a final `result {...}` JSON
// line on stdout, and one `error: ...` line on stderr when it fails.
int run_lockstep(Simulator &sim, const LockstepOptions &opt, FaultSchedule &faults);

} // namespace plant

// Fault injection: `--fault KIND:START_S:DURATION_S[:key=value,...]`, its schedule over the
// run's steps, and what an active fault does to the link, the encoders and the physics.
// A fault is active at step k when its window [START, START + DURATION) holds t_k = k * period.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <random>
#include <string>
#include <vector>

#include "plant/dynamics.hpp"
#include "plant/simulator.hpp"

namespace plant
{

enum class FaultKind {
    kDrop,
    kDelay,
    kDuplicate,
    kReorder,
    kCorrupt,
    kCut,
    kEncoderStuck,
    kEncoderGlitch,
    kEncoderNoise,
    kSlip,
    kStall,
    kSupplySag,
    kLoadStep,
    kFirmwareKill,
    kTargetFault, // the bench asks the target to fault (a PIL image's FAULT_TRIGGER): no physics
};

const char *fault_kind_name(FaultKind kind);
// Acts on the lock-step link or the firmware: needs a firmware, never acts on step 0 (the
// start-up handshake, repeated until the firmware is configured).
bool fault_on_link(FaultKind kind);

struct FaultSpec {
    FaultKind kind = FaultKind::kDrop;
    std::string text; // as given on the command line
    double start_s = 0.0;
    double duration_s = 0.0;
    // Parameters; each kind reads its own (faults.cpp lists which).
    double p = 1.0;        // drop, duplicate, reorder, corrupt: probability per sample
    double ms = 5.0;       // delay
    int wheel = 0;         // encoder_*, slip, stall; -1: every wheel (encoder_noise)
    double counts = 20000; // encoder_glitch
    double sigma = 20.0;   // encoder_noise, counts
    double grip = 0.2;     // slip
    double volts = 9.0;    // supply_sag
    double kg = 20.0;      // load_step

    // fault_t.wheel and fault_t.value: the wheel (-1: all or none) and the kind's parameter.
    int message_wheel() const;
    double message_value() const;
};

// Parses one --fault value. Returns the cause of a refusal, empty when taken.
std::string parse_fault(const std::string &text, FaultSpec &out);

// What the faults active at one step do.
struct StepFaults {
    bool withhold = false; // drop or cut: the sample is not sent
    bool corrupt = false;  // the sample is sent damaged
    int corrupt_bit = 0;   // 0..63: which bit of the fingerprint (LCM) or, mod 8, the CRC (CAN)
    bool duplicate = false;
    bool reorder = false;
    bool kill = false;     // firmware_kill begins at this step
    int delay_steps = -1;  // a delay is active: commands are applied this many steps late
    Conditions conditions; // the physics during this step's integration
};

// A fault's window begins (active) or ends at a step.
struct FaultEvent {
    std::size_t index; // into FaultSchedule::specs()
    bool active;
};

class FaultSchedule
{
  public:
    // Randomness comes from its own generators, seeded from the run's seed: the encoder noise
    // and every run without faults stay as they are, and one seed gives one fault schedule.
    FaultSchedule(std::vector<FaultSpec> specs, const Params &p);

    bool empty() const
    {
        return specs_.empty();
    }
    bool has_link_fault() const;

    // Enters step k (simulated time utime_us): the windows that begin or end there, and what
    // the active faults do. Call once per step, in order.
    void enter(std::int64_t k, std::int64_t utime_us, StepFaults &out, std::vector<FaultEvent> &events);
    // The counters the firmware reads at the step entered last, from the true readings
    // (Simulator::encoder_readings): encoder_noise, then encoder_stuck, then encoder_glitch.
    std::array<std::int32_t, 3> sense(const std::array<double, 3> &readings);
    // The windows still open when the run ends: each ends there.
    void close(std::vector<FaultEvent> &events);

    const std::vector<FaultSpec> &specs() const
    {
        return specs_;
    }
    std::int64_t steps_active(std::size_t i) const
    {
        return live_[i].steps;
    }
    // [{"kind", "start_s", "duration_s", "steps"}, ...] for the result line.
    std::string result_json() const;

  private:
    struct Live {
        std::int64_t start_us = 0, end_us = 0;
        bool active = false;
        bool first = false; // this step is the window's first
        std::int64_t steps = 0;
        std::mt19937_64 rng;
        std::normal_distribution<double> normal{ 0.0, 1.0 };
        std::int32_t stuck = 0; // encoder_stuck: the reading at the window's start
    };
    double uniform(Live &l);

    std::vector<FaultSpec> specs_;
    std::vector<Live> live_;
    Conditions nominal_;
    double period_ms_;
};

// The delay fault's FIFO. Within the window each command is applied `lag` steps after its
// step (the last applied one is held until the FIFO fills); after it the lag shrinks by one
// step per step, the oldest queued command skipped each time, down to direct application.
class DelayLine
{
  public:
    // At every step with a command: the lag (-1: no delay active) and the command received.
    // Returns true with `out` set to the command to apply, false to hold the last one.
    bool process(int lag, const Command &received, Command &out);

  private:
    std::deque<Command> queue_;
    int lag_ = 0;
};

} // namespace plant

// Replay: the host build of the firmware's portable core (the SIL's, plant/sil.hpp) handed a
// recorded run's inputs again, in the log's order: the bench's RUN and PATH, the plant's SENSORS
// and clock ticks, of the run's session only. Its replies are what the target should have sent.
#pragma once

#include <cstdint>
#include <string>

namespace plant
{

// The files of the folder `out` that run_replay writes: the firmware's actuators_t and
// telemetry_t replies, each file the messages of its type one after another, as encoded.
inline constexpr const char *kTelemetryFile = "telemetry";
inline constexpr const char *kActuatorsFile = "actuators";

// Replays the LCM log `in` for the run of channel prefix `prefix` and session `session`, and
// writes the firmware's replies, in the order it gave them, to the two files of the existing
// folder `out` (kTelemetryFile, kActuatorsFile). sil::begin and sil::option come first;
// on success it prints `replayed PREFIX SESSION` (16 hex digits) on stderr. Only the message's
// fixed head is read here: the firmware's codec checks the rest, as it does on the bus.
// A firmware_kill fault's start (<prefix>FAULT) ends the replay there: the SIL firmware stays
// down. The session's first PATH, PLAN and RUN are handed over before anything else, wherever
// the log holds them, and their repeats not at all: the firmware held them at step 0 (the plant
// steps once its FACTS say so), and the plant may have read them late. Until the firmware
// answers a sample, the last one is handed over again after each other RUN. Returns an exit status of plant/lockstep.hpp, with one line on stderr when it fails.
int run_replay(const std::string &in, const std::string &out, const std::string &prefix,
               std::uint64_t session);

} // namespace plant

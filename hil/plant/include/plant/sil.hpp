// SIL: the firmware's portable parts on the posix board and the sil link, in the plant's
// process (firmware/links/sil/). The plant hands it raw LCM messages (its samples and clock
// ticks, the bench's RUN and PATH); the firmware answers at once through the sink, with the
// ACTUATORS and TELEMETRY an LCM firmware would publish.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace plant
{
namespace sil
{

enum class In { kSensors, kRun, kPath, kPlan };
using Sink = std::function<void(const char *suffix, const std::uint8_t *data, unsigned size)>;

// The supervisor's defaults; false if the compiled gains fail their check.
bool begin();
// One firmware option (ot_run_options: --safe-state, --link-timeout-ms, ...): 1 taken, 0 not
// one of them, -1 a bad value (one line on stderr).
int option(const char *flag, const char *value);
// The session from $OMNITRACK_SESSION (OT_ENV_SESSION), pinned on the firmware's replies: false if malformed.
bool session();
// The session pinned on the firmware's replies, as sil::session would take it from the environment.
void pin_session(std::uint64_t session);
// Brings the firmware up with its replies going to sink: false (one line on stderr) if it fails.
bool start(Sink sink);
// One raw message; true once the firmware has handled a stop.
bool deliver(In in, const void *data, unsigned size);
// Bridges off; the supervisor's report on stderr, as the firmware process gives it.
void stop();

} // namespace sil
} // namespace plant

// The run's session identifier, which the bench gives the plant and the firmware alike in the
// environment: unlike a command line, the environment of a process is readable only by its own user.
#pragma once

#include <cstdint>

#include "ot_protocol.h"

namespace plant
{

constexpr const char *kSessionEnv = OT_ENV_SESSION; // protocol.toml's name, the firmware's too

// The session from `text`, 1 to 16 hex digits; nullptr (unset) is session 0. False if malformed.
bool parse_session(const char *text, std::uint64_t &session);

} // namespace plant

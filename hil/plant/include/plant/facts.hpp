// What the firmware says it was built for (firmware_facts_t over LCM and SIL, FACTS_A and
// FACTS_B over CAN), and what the bench expects of it: step 0 waits for the one, and a run whose
// firmware says otherwise is refused before its first sample.
#pragma once

#include <cstdint>
#include <string>

namespace plant
{

struct FirmwareFacts {
    std::string board; // empty over CAN, which carries board_id alone
    std::uint32_t board_id = 0;
    long pwm_period_counts = 0;
    long control_period_us = 0;
    std::string robot_sha256; // over CAN its first 8 hex digits
    long plan_knots = 0;      // the timing plan it holds: 0 none, -1 an upload it refused
    std::uint32_t plan_crc32 = 0;
};

struct ExpectedFacts {
    bool set = false;
    std::string board;
    long pwm_period_counts = 0;
    long control_period_us = 0;
    std::string robot_sha256; // 64 hex digits
    long plan_knots = 0;      // the plan the bench sent (0: none)
    std::uint32_t plan_crc32 = 0;
};

// FNV-1a of a board's name, as the firmware computes it (firmware/proto/ot_facts.h).
std::uint32_t board_id_of(const std::string &name);

// --expect-facts board=NAME,pwm_period_counts=N,control_period_us=N,robot_sha256=HEX
// [,plan_knots=N,plan_crc32=N]: "" and out set, or what is wrong with the text.
std::string parse_expected_facts(const std::string &text, ExpectedFacts &out);

// "" when the firmware is what was expected (board, periods, gains, and no refused plan), else
// what it said against what was expected: the run is refused.
std::string facts_mismatch(const FirmwareFacts &got, const ExpectedFacts &want);

// Whether it holds the expected plan; until it does, step 0 waits (the plan may still be on its
// way over a slow link).
bool plan_ready(const FirmwareFacts &got, const ExpectedFacts &want);

} // namespace plant

#include "plant/facts.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

extern "C" std::uint32_t ot_facts_board_id(const char *name); // firmware/proto/ot_facts.h

namespace plant
{

std::uint32_t board_id_of(const std::string &name)
{
    return ot_facts_board_id(name.c_str());
}

namespace
{

bool whole(const std::string &text, long lo, long hi, long &out)
{
    if (text.empty() || text.size() > 10 || text.find_first_not_of("0123456789") != std::string::npos)
        return false;
    out = std::strtol(text.c_str(), nullptr, 10);
    return out >= lo && out <= hi;
}

bool board_name(const std::string &s)
{
    return !s.empty() && s.size() <= 64
           && s.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-")
                  == std::string::npos;
}

bool hex64(const std::string &s)
{
    return s.size() == 64 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
}

} // namespace

std::string parse_expected_facts(const std::string &text, ExpectedFacts &out)
{
    ExpectedFacts e;
    unsigned seen = 0;
    long crc = 0;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t end = std::min(text.find(',', at), text.size());
        const std::string item = text.substr(at, end - at);
        const std::size_t eq = item.find('=');
        const std::string key = item.substr(0, eq),
                          value = eq == std::string::npos ? "" : item.substr(eq + 1);
        if (key == "board" && board_name(value)) {
            e.board = value;
            seen |= 1u;
        } else if (key == "pwm_period_counts" && whole(value, 1, 65535, e.pwm_period_counts)) {
            seen |= 2u;
        } else if (key == "control_period_us" && whole(value, 1, 65535, e.control_period_us)) {
            seen |= 4u;
        } else if (key == "robot_sha256" && hex64(value)) {
            e.robot_sha256 = value;
            seen |= 8u;
        } else if (key == "plan_knots" && whole(value, 0, 65535, e.plan_knots)) {
        } else if (key == "plan_crc32" && whole(value, 0, 4294967295L, crc)) {
            e.plan_crc32 = static_cast<std::uint32_t>(crc);
        } else {
            return "--expect-facts: bad item '" + item
                   + "' (board=NAME,pwm_period_counts=1..65535,control_period_us=1..65535,robot_sha256=64 "
                     "hex digits,plan_knots=0..65535,plan_crc32=0..2^32-1)";
        }
        at = end + 1;
    }
    if (seen != 15u)
        return "--expect-facts: needs board, pwm_period_counts, control_period_us and robot_sha256";
    e.set = true;
    out = e;
    return "";
}

std::string facts_mismatch(const FirmwareFacts &got, const ExpectedFacts &want)
{
    std::string said;
    auto add = [&](const std::string &what) { said += (said.empty() ? "" : "; ") + what; };
    const bool board_ok =
        got.board.empty() ? got.board_id == board_id_of(want.board) : got.board == want.board;
    if (!board_ok) {
        char id[16];
        std::snprintf(id, sizeof id, "%08x", static_cast<unsigned>(got.board_id));
        add("board " + (got.board.empty() || !board_name(got.board) ? std::string("id ") + id : got.board)
            + ", not " + want.board);
    }
    if (got.pwm_period_counts != want.pwm_period_counts)
        add("PWM period " + std::to_string(got.pwm_period_counts) + ", not "
            + std::to_string(want.pwm_period_counts));
    if (got.control_period_us != want.control_period_us)
        add("control period " + std::to_string(got.control_period_us) + " us, not "
            + std::to_string(want.control_period_us) + " us");
    // CAN carries the hash's first 8 digits: a prefix is compared as one.
    const std::string &sha = got.robot_sha256;
    const bool sha_ok = sha.size() == 64 ? sha == want.robot_sha256
                                         : sha.size() == 8 && want.robot_sha256.compare(0, 8, sha) == 0;
    const bool printable =
        !sha.empty() && sha.size() <= 64 && sha.find_first_not_of("0123456789abcdef") == std::string::npos;
    if (!sha_ok)
        add("the gains of robot file " + (printable ? sha : std::string("(not a hash)")) + ", not "
            + want.robot_sha256);
    if (got.plan_knots < 0)
        add("a timing plan it refused (not whole, or out of range, when it came)");
    return said;
}

bool plan_ready(const FirmwareFacts &got, const ExpectedFacts &want)
{
    return got.plan_knots == want.plan_knots && got.plan_crc32 == want.plan_crc32;
}

} // namespace plant

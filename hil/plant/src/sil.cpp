#include "plant/sil.hpp"

#include <cstdio>
#include <utility>

// The firmware's headers are C11: its _Static_assert is C++'s static_assert.
#define _Static_assert static_assert
extern "C" {
#include "ot_link_sil.h"
#include "ot_run_options.h"
}

namespace plant
{
namespace sil
{
namespace
{

ot_loop_t g_loop; // static storage: the firmware allocates nothing
Sink g_sink;

void on_reply(void *ctx, const char *suffix, const std::uint8_t *data, std::uint32_t size)
{
    (void)ctx;
    if (g_sink)
        g_sink(suffix, data, size);
}

ot_lcm_in_t to_c(In in)
{
    return in == In::kSensors ? OT_LCM_SENSORS
           : in == In::kRun   ? OT_LCM_RUN
           : in == In::kPath  ? OT_LCM_PATH
                              : OT_LCM_PLAN;
}

} // namespace

bool begin()
{
    return ot_run_options_begin(&g_loop) != 0;
}

int option(const char *flag, const char *value)
{
    return ot_run_option(&g_loop, flag, value);
}

bool session()
{
    const int got = ot_run_options_session(&g_loop);
    if (got < 0)
        return false;
    if (g_loop.session_given)
        ot_link_sil_set_session(g_loop.session);
    return true;
}

void pin_session(std::uint64_t session)
{
    g_loop.session = session;
    g_loop.session_given = 1;
    ot_link_sil_set_session(session);
}

bool start(Sink sink)
{
    g_sink = std::move(sink);
    ot_link_sil_set_sink(on_reply, nullptr);
    if (ot_link_sil_start(&g_loop) != OT_OK) {
        std::fprintf(stderr, "error: the in-process firmware did not start (part %d failed)\n",
                     static_cast<int>(g_loop.failed));
        return false;
    }
    return true;
}

bool deliver(In in, const void *data, unsigned size)
{
    return ot_link_sil_deliver(&g_loop, to_c(in), data, size) != 0;
}

void stop()
{
    ot_link_sil_stop();
    ot_run_options_report(&g_loop);
    if (ot_link_sil_refused() > 0u)
        std::fprintf(stderr, "sil: %u messages refused before decoding (size or length fields)\n",
                     static_cast<unsigned>(ot_link_sil_refused()));
}

} // namespace sil
} // namespace plant

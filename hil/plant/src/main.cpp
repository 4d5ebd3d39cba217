// omnitrack-plant: the HIL plant emulator. Lock-step over LCM by default; --open-loop for checks.
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/prctl.h>
#include <unistd.h>

#include <vector>

#include "plant/faults.hpp"
#include "plant/lockstep.hpp"
#include "plant/open_loop.hpp"
#include "plant/session.hpp"
#include "plant/replay.hpp"
#include "plant/sil.hpp"

namespace
{

const char *kUsage =
    "usage: omnitrack-plant --lcm-url URL --prefix PREFIX [--log FILE] [--set KEY=VALUE]... [--pace N | "
    "--realtime]\n"
    "                       [--step-timeout S] [--startup-timeout S] [--progress-every N] [--plant-every N]\n"
    "                       [--fault SPEC]...\n"
    "                       [--can slcan:127.0.0.1:PORT|socketcan:IFACE [--can-log FILE] [--node N]]\n"
    "                       [--sil [--safe-state coast|brake|hold] [--link-timeout-ms N] [--stall-ms N]\n"
    "                        [--track-error-mm N]]\n"
    "       omnitrack-plant --open-loop U1,U2,U3 [--open-loop-hz F] [--open-loop-trace] [--set "
    "KEY=VALUE]...\n"
    "                       [--fault SPEC]...\n"
    "       omnitrack-plant --sil [firmware options] --replay RUN.lcmlog --prefix PREFIX --records DIR\n"
    "       omnitrack-plant --derivative U1,U2,U3 [--set KEY=VALUE]... [--fault SPEC]...\n"
    "\n"
    "  --await-bench   step 0's sample goes out once the bench's bench_info_t is logged\n"
    "  --expect-facts board=NAME,pwm_period_counts=N,control_period_us=N,robot_sha256=HEX\n"
    "                  and once the firmware's facts are these; other facts: exit 11\n"
    "  --pace N    N times real time, 0..1000 (0: as fast as lock-step allows; --realtime is 1)\n"
    "  --plant-every N   PLANT on the bus every N steps (default 10), and the first and the last;\n"
    "              the log holds every step's\n"
    "  --fault KIND:START_S:DURATION_S[:key=value[,key=value...]]   active for t in [START, START+DURATION)\n"
    "      link (lock-step only, never step 0): drop (p=1), delay (ms=5), duplicate (p=1),\n"
    "          reorder (p=1), corrupt (p=1), cut, firmware_kill, target_fault\n"
    "      encoders: encoder_stuck (wheel=0), encoder_glitch (wheel=0, counts=20000),\n"
    "          encoder_noise (wheel=-1: all, sigma=20)\n"
    "      physics: slip (wheel=0, grip=0.2), stall (wheel=0), supply_sag (volts=9), load_step (kg=20)\n"
    "  --sil       the firmware runs in this process (no firmware process): the plant hands it each\n"
    "              sample and the bench's RUN and PATH, and logs its replies; the options after it are\n"
    "              the firmware's (omnitrack-fw --help). Without --log nothing is written.\n"
    "  --replay RUN.lcmlog   no plant: the in-process firmware is handed the RUN, PATH and SENSORS\n"
    "              of the prefix's channels and the session's, in order; its replies go to the files\n"
    "              telemetry and actuators of the folder DIR, each its messages one after another\n"
    "  The session comes from $" OT_ENV_SESSION " (1 to 16 hex digits; unset: 0).\n";

// One line naming the cause: the bench reports a plant's last stderr line as why it did not start.
int usage_error(const std::string &message)
{
    std::fprintf(stderr, "error: %s (omnitrack-plant --help gives the usage)\n", message.c_str());
    return plant::kUsage;
}

// A bad --fault is named as given, then why: "error: --fault SPEC: cause".
int fault_error(const std::string &spec, const std::string &cause)
{
    std::fprintf(stderr, "error: --fault %s: %s\n", spec.c_str(), cause.c_str());
    return plant::kUsage;
}

bool parse_number(const char *text, double &out)
{
    char *end = nullptr;
    out = std::strtod(text, &end);
    return *text != '\0' && *end == '\0';
}

} // namespace

int main(int argc, char **argv)
{
    // The plant dies with the bench that started it, even one killed with SIGKILL; its SIGTERM
    // handler still closes the log.
    const pid_t parent = getppid();
    if (prctl(PR_SET_PDEATHSIG, SIGTERM) != 0 || getppid() != parent)
        return plant::kStopped;
    plant::Params params;
    plant::LockstepOptions opt;
    bool open_loop = false;
    bool derivative = false;
    plant::Vec3 amplitude = plant::Vec3::Zero();
    double hz = 0.0;
    bool trace = false;
    std::vector<plant::FaultSpec> faults;
    std::string replay, records;
    // Read before the options, as the firmware does: a bench that sets a bad one fails at once.
    const char *session_text = std::getenv(plant::kSessionEnv);
    if (!plant::parse_session(session_text, opt.session)) {
        std::fprintf(stderr, "error: $%s: 1 to 16 hex digits\n", plant::kSessionEnv);
        return plant::kUsage;
    }
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (arg == "-h" || arg == "--help") {
            std::fputs(kUsage, stdout);
            return 0;
        }
        if (arg == "--realtime") {
            opt.pace = 1;
            continue;
        }
        if (arg == "--await-bench") {
            opt.await_bench = true;
            continue;
        }
        if (arg == "--sil") {
            if (!opt.sil && !plant::sil::begin()) {
                std::fprintf(stderr, "error: the compiled gains fail their check\n");
                return plant::kSilError;
            }
            opt.sil = true;
            continue;
        }
        if (arg == "--open-loop-trace") {
            trace = true;
            continue;
        }
        if (i + 1 >= argc)
            return usage_error("missing value after " + arg);
        const char *value = argv[++i];
        double number = 0.0;
        // The firmware's own options, in SIL only: they follow --sil.
        const int fw_option = opt.sil ? plant::sil::option(arg.c_str(), value) : 0;
        if (fw_option < 0)
            return plant::kUsage;
        if (fw_option > 0)
            continue;
        if (arg == "--lcm-url") {
            opt.lcm_url = value;
        } else if (arg == "--records") {
            records = value;
        } else if (arg == "--log") {
            opt.log_path = value;
        } else if (arg == "--expect-facts") {
            const std::string err = plant::parse_expected_facts(value, opt.expect_facts);
            if (!err.empty())
                return usage_error(err);
        } else if (arg == "--replay") {
            replay = value;
        } else if (arg == "--prefix") {
            opt.prefix = value;
        } else if (arg == "--can") {
            opt.can = value;
        } else if (arg == "--can-log") {
            opt.can_log = value;
        } else if (arg == "--node" && parse_number(value, number) && number >= 0 && number <= 63
                   && number == static_cast<int>(number)) {
            opt.can_node = static_cast<int>(number);
        } else if (arg == "--set") {
            const char *eq = std::strchr(value, '=');
            if (!eq)
                return usage_error(std::string("--set needs KEY=VALUE, got '") + value + "'");
            const std::string err = plant::set_param(params, std::string(value, eq), eq + 1);
            if (!err.empty())
                return usage_error(err);
        } else if (arg == "--pace") {
            if (!parse_number(value, number) || number < 0 || number > 1000 || number != std::floor(number))
                return usage_error(std::string("--pace: a whole factor 0..1000, got '") + value + "'");
            opt.pace = static_cast<int>(number);
        } else if (arg == "--fault") {
            plant::FaultSpec f;
            const std::string err = plant::parse_fault(value, f);
            if (!err.empty())
                return fault_error(value, err);
            faults.push_back(f);
        } else if (arg == "--step-timeout" && parse_number(value, number) && number > 0) {
            opt.step_timeout_s = number;
        } else if (arg == "--startup-timeout" && parse_number(value, number) && number > 0) {
            opt.startup_timeout_s = number;
        } else if (arg == "--progress-every" && parse_number(value, number) && number >= 0 && number <= 1e9) {
            opt.progress_every = static_cast<int>(number);
        } else if (arg == "--plant-every") {
            if (!parse_number(value, number) || number < 1 || number > 1e6 || number != std::floor(number))
                return usage_error(std::string("--plant-every: a whole number of steps 1..1000000, got '")
                                   + value + "'");
            opt.plant_every = static_cast<int>(number);
        } else if (arg == "--open-loop") {
            plant::Params scratch;
            const std::string err = plant::set_param(scratch, "x0", value);
            if (!err.empty())
                return usage_error("--open-loop needs three numbers");
            amplitude = plant::Vec3(scratch.x0[0], scratch.x0[1], scratch.x0[2]);
            open_loop = true;
        } else if (arg == "--derivative") {
            plant::Params scratch;
            const std::string err = plant::set_param(scratch, "x0", value);
            if (!err.empty())
                return usage_error("--derivative needs three numbers");
            amplitude = plant::Vec3(scratch.x0[0], scratch.x0[1], scratch.x0[2]);
            derivative = true;
        } else if (arg == "--open-loop-hz" && parse_number(value, number) && number >= 0) {
            hz = number;
        } else {
            return usage_error("bad option or value: " + arg + " " + value);
        }
    }
    const std::string err = plant::validate(params);
    if (!err.empty())
        return usage_error(err);
    if (open_loop || derivative)
        for (const auto &f : faults)
            if (plant::fault_on_link(f.kind))
                return fault_error(f.text,
                                   "a link fault needs the lock-step, not --open-loop or --derivative");
    if (!records.empty() && replay.empty())
        return usage_error("--records is the output of --replay");
    if (!replay.empty()) {
        if (!opt.sil || records.empty() || opt.prefix.empty() || !opt.log_path.empty()
            || std::getenv(plant::kSessionEnv) == nullptr)
            return usage_error("--replay needs --sil, --prefix, --records (not --log) and the run's "
                               "session in $" OT_ENV_SESSION);
        return plant::run_replay(replay, records, opt.prefix, opt.session);
    }
    if (!open_loop && !derivative && opt.lcm_url.empty())
        return usage_error("--lcm-url is required");
    if (opt.sil && (open_loop || derivative || !opt.can.empty()))
        return usage_error("--sil is a lock-step run over LCM: not with --open-loop, --derivative or --can");
    if (opt.sil && !plant::sil::session()) {
        std::fprintf(stderr, "error: $%s: 1 to 16 hex digits\n", plant::kSessionEnv);
        return plant::kUsage;
    }
    plant::Simulator sim(params);
    plant::FaultSchedule schedule(faults, params);
    if (derivative)
        return plant::print_derivative(sim, amplitude, schedule);
    if (open_loop)
        return plant::run_open_loop(sim, amplitude, hz, schedule, trace);
    return plant::run_lockstep(sim, opt, schedule);
}

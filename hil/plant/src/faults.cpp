#include "plant/faults.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

#include "plant/params.hpp"

namespace plant
{
namespace
{

struct KindInfo {
    FaultKind kind;
    const char *name;
    const char *keys; // the keys it takes, comma-separated
};

const KindInfo kKinds[] = {
    { FaultKind::kDrop, "drop", "p" },
    { FaultKind::kDelay, "delay", "ms" },
    { FaultKind::kDuplicate, "duplicate", "p" },
    { FaultKind::kReorder, "reorder", "p" },
    { FaultKind::kCorrupt, "corrupt", "p" },
    { FaultKind::kCut, "cut", "" },
    { FaultKind::kEncoderStuck, "encoder_stuck", "wheel" },
    { FaultKind::kEncoderGlitch, "encoder_glitch", "wheel,counts" },
    { FaultKind::kEncoderNoise, "encoder_noise", "wheel,sigma" },
    { FaultKind::kSlip, "slip", "wheel,grip" },
    { FaultKind::kStall, "stall", "wheel" },
    { FaultKind::kSupplySag, "supply_sag", "volts" },
    { FaultKind::kLoadStep, "load_step", "kg" },
    { FaultKind::kFirmwareKill, "firmware_kill", "" },
    { FaultKind::kTargetFault, "target_fault", "" },
};

const KindInfo &info(FaultKind kind)
{
    for (const auto &k : kKinds)
        if (k.kind == kind)
            return k;
    return kKinds[0];
}

std::vector<std::string> split(const std::string &text, char sep)
{
    std::vector<std::string> out;
    std::string item;
    std::stringstream ss(text);
    while (std::getline(ss, item, sep))
        out.push_back(item);
    if (!text.empty() && text.back() == sep)
        out.emplace_back();
    return out;
}

// A finite number within [lo, hi], a whole one if whole.
std::string number(const std::string &name, const std::string &text, double lo, double hi, bool whole,
                   double &out)
{
    if (!parse_finite(text, out))
        return name + ": not a finite number: '" + text + "'";
    if (whole && out != std::floor(out))
        return name + ": not a whole number: '" + text + "'";
    if (out < lo || out > hi) {
        std::ostringstream os;
        os << name << ": must be in "
           << "[" << lo << ", " << hi << "], got '" << text << "'";
        return os.str();
    }
    return "";
}

std::string set_key(FaultSpec &f, const std::string &key, const std::string &value)
{
    double v = 0.0;
    std::string err;
    if (key == "p") {
        err = number(key, value, 0.0, 1.0, false, f.p);
    } else if (key == "ms") {
        err = number(key, value, 0.0, 60000.0, false, f.ms);
    } else if (key == "wheel") {
        const double lo = f.kind == FaultKind::kEncoderNoise ? -1.0 : 0.0;
        err = number(key, value, lo, 2.0, true, v);
        f.wheel = static_cast<int>(v);
    } else if (key == "counts") {
        err = number(key, value, -2147483647.0, 2147483647.0, true, f.counts);
    } else if (key == "sigma") {
        err = number(key, value, 0.0, 1e9, false, f.sigma);
    } else if (key == "grip") {
        err = number(key, value, 0.0, 1.0, false, f.grip);
    } else if (key == "volts") {
        err = number(key, value, 0.0, 1000.0, false, f.volts);
    } else if (key == "kg") {
        err = number(key, value, 0.0, 10000.0, false, f.kg);
    }
    return err;
}

} // namespace

const char *fault_kind_name(FaultKind kind)
{
    return info(kind).name;
}

bool fault_on_link(FaultKind kind)
{
    switch (kind) {
    case FaultKind::kDrop:
    case FaultKind::kDelay:
    case FaultKind::kDuplicate:
    case FaultKind::kReorder:
    case FaultKind::kCorrupt:
    case FaultKind::kCut:
    case FaultKind::kFirmwareKill:
    case FaultKind::kTargetFault:
        return true;
    default:
        return false;
    }
}

int FaultSpec::message_wheel() const
{
    switch (kind) {
    case FaultKind::kEncoderStuck:
    case FaultKind::kEncoderGlitch:
    case FaultKind::kEncoderNoise:
    case FaultKind::kSlip:
    case FaultKind::kStall:
        return wheel;
    default:
        return -1;
    }
}

double FaultSpec::message_value() const
{
    switch (kind) {
    case FaultKind::kDrop:
    case FaultKind::kDuplicate:
    case FaultKind::kReorder:
    case FaultKind::kCorrupt:
        return p;
    case FaultKind::kDelay:
        return ms;
    case FaultKind::kEncoderGlitch:
        return counts;
    case FaultKind::kEncoderNoise:
        return sigma;
    case FaultKind::kSlip:
        return grip;
    case FaultKind::kSupplySag:
        return volts;
    case FaultKind::kLoadStep:
        return kg;
    default:
        return 0.0;
    }
}

std::string parse_fault(const std::string &text, FaultSpec &out)
{
    const std::vector<std::string> parts = split(text, ':');
    if (parts.size() < 3 || parts.size() > 4)
        return "expected KIND:START_S:DURATION_S[:key=value[,key=value...]]";
    FaultSpec f;
    f.text = text;
    const KindInfo *kind = nullptr;
    for (const auto &k : kKinds)
        if (parts[0] == k.name)
            kind = &k;
    if (!kind) {
        std::string names;
        for (const auto &k : kKinds)
            names += std::string(names.empty() ? "" : ", ") + k.name;
        return "unknown kind '" + parts[0] + "' (" + names + ")";
    }
    f.kind = kind->kind;
    if (f.kind == FaultKind::kEncoderNoise)
        f.wheel = -1;
    std::string err = number("START_S", parts[1], 0.0, 1e9, false, f.start_s);
    if (err.empty())
        err = number("DURATION_S", parts[2], 0.0, 1e9, false, f.duration_s);
    if (!err.empty())
        return err;
    if (parts.size() == 4) {
        const std::vector<std::string> allowed = split(kind->keys, ',');
        std::set<std::string> seen;
        if (parts[3].empty())
            return "expected key=value after the third ':'";
        for (const std::string &item : split(parts[3], ',')) {
            const auto eq = item.find('=');
            if (eq == std::string::npos || eq == 0)
                return "expected key=value, got '" + item + "'";
            const std::string key = item.substr(0, eq);
            if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
                return "unknown key '" + key + "' for " + kind->name
                       + (*kind->keys ? std::string(" (") + kind->keys + ")"
                                      : std::string(" (it takes none)"));
            if (!seen.insert(key).second)
                return "key '" + key + "' given twice";
            err = set_key(f, key, item.substr(eq + 1));
            if (!err.empty())
                return err;
        }
    }
    out = f;
    return "";
}

FaultSchedule::FaultSchedule(std::vector<FaultSpec> specs, const Params &p)
    : specs_(std::move(specs)), live_(specs_.size()), nominal_(Conditions::nominal(p)),
      period_ms_(p.control_period_s * 1e3)
{
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        Live &l = live_[i];
        l.start_us = std::llround(specs_[i].start_s * 1e6);
        l.end_us = l.start_us + std::llround(specs_[i].duration_s * 1e6);
        // One generator per fault: adding or moving one fault leaves the others' draws alone.
        l.rng.seed((p.seed ^ 0x9E3779B97F4A7C15ULL) + i * 0xBF58476D1CE4E5B9ULL);
    }
}

bool FaultSchedule::has_link_fault() const
{
    for (const auto &f : specs_)
        if (fault_on_link(f.kind))
            return true;
    return false;
}

double FaultSchedule::uniform(Live &l)
{
    // 53 random bits in [0, 1): the same on every standard library, unlike uniform_real_distribution.
    return static_cast<double>(l.rng() >> 11) * 0x1.0p-53;
}

void FaultSchedule::enter(std::int64_t k, std::int64_t utime_us, StepFaults &out,
                          std::vector<FaultEvent> &events)
{
    out = StepFaults{};
    out.conditions = nominal_;
    bool sagged = false;
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        const FaultSpec &f = specs_[i];
        Live &l = live_[i];
        const bool in = utime_us >= l.start_us && utime_us < l.end_us && !(fault_on_link(f.kind) && k == 0);
        l.first = in && !l.active;
        if (in != l.active)
            events.push_back({ i, in });
        l.active = in;
        if (!in)
            continue;
        ++l.steps;
        Conditions &c = out.conditions;
        switch (f.kind) {
        case FaultKind::kDrop:
            out.withhold |= uniform(l) < f.p;
            break;
        case FaultKind::kCut:
            out.withhold = true;
            break;
        case FaultKind::kCorrupt:
            if (uniform(l) < f.p) {
                out.corrupt = true;
                out.corrupt_bit = static_cast<int>(l.rng() & 63u);
            }
            break;
        case FaultKind::kDuplicate:
            out.duplicate |= uniform(l) < f.p;
            break;
        case FaultKind::kReorder:
            out.reorder |= uniform(l) < f.p;
            break;
        case FaultKind::kDelay:
            out.delay_steps = std::max(out.delay_steps, static_cast<int>(std::llround(f.ms / period_ms_)));
            break;
        case FaultKind::kFirmwareKill:
            out.kill |= l.first;
            break;
        case FaultKind::kTargetFault:
            break; // the bench sends the trigger when the plant announces the window (stdout)
        case FaultKind::kSupplySag:
            c.supply_voltage_v = sagged ? std::min(c.supply_voltage_v, f.volts) : f.volts;
            sagged = true;
            break;
        case FaultKind::kLoadStep:
            c.extra_mass_kg += f.kg;
            break;
        case FaultKind::kSlip:
            c.grip(f.wheel) *= f.grip;
            break;
        case FaultKind::kStall:
            c.locked[static_cast<std::size_t>(f.wheel)] = true;
            break;
        case FaultKind::kEncoderStuck:
        case FaultKind::kEncoderGlitch:
        case FaultKind::kEncoderNoise:
            break; // in sense()
        }
    }
}

std::array<std::int32_t, 3> FaultSchedule::sense(const std::array<double, 3> &readings)
{
    std::array<double, 3> r = readings;
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        const FaultSpec &f = specs_[i];
        if (live_[i].active && f.kind == FaultKind::kEncoderNoise)
            for (int w = 0; w < 3; ++w)
                if (f.wheel < 0 || f.wheel == w)
                    r[static_cast<std::size_t>(w)] += f.sigma * live_[i].normal(live_[i].rng);
    }
    std::array<std::int32_t, 3> counts{};
    for (std::size_t w = 0; w < 3; ++w)
        counts[w] = Simulator::counter(r[w]);
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        const FaultSpec &f = specs_[i];
        Live &l = live_[i];
        if (!l.active)
            continue;
        const auto w = static_cast<std::size_t>(f.wheel);
        if (f.kind == FaultKind::kEncoderStuck) {
            if (l.first)
                l.stuck = counts[w];
            counts[w] = l.stuck;
        } else if (f.kind == FaultKind::kEncoderGlitch && l.first) {
            // The counter wraps as int32, like the readings themselves.
            const auto sum = static_cast<std::uint32_t>(counts[w]) + static_cast<std::uint32_t>(f.counts);
            counts[w] = static_cast<std::int32_t>(sum);
        }
    }
    return counts;
}

void FaultSchedule::close(std::vector<FaultEvent> &events)
{
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        if (live_[i].active)
            events.push_back({ i, false });
        live_[i].active = false;
    }
}

std::string FaultSchedule::result_json() const
{
    std::string out = "[";
    for (std::size_t i = 0; i < specs_.size(); ++i) {
        char item[200];
        std::snprintf(item, sizeof item,
                      "%s{\"kind\": \"%s\", \"start_s\": %.17g, \"duration_s\": %.17g, \"steps\": %lld}",
                      i ? ", " : "", fault_kind_name(specs_[i].kind), specs_[i].start_s, specs_[i].duration_s,
                      static_cast<long long>(live_[i].steps));
        out += item;
    }
    return out + "]";
}

bool DelayLine::process(int lag, const Command &received, Command &out)
{
    if (lag >= 0)
        lag_ = lag;
    else if (lag_ > 0)
        --lag_;
    if (lag_ == 0 && queue_.empty()) {
        out = received; // no delay and nothing held back: as the queue would give it, without it
        return true;
    }
    queue_.push_back(received);
    const auto depth = static_cast<std::size_t>(lag_) + 1;
    while (queue_.size() > depth)
        queue_.pop_front();
    if (queue_.size() < depth)
        return false;
    out = queue_.front();
    queue_.pop_front();
    return true;
}

} // namespace plant

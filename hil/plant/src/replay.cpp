#include "plant/replay.hpp"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <stdio_ext.h>
#include <string_view>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "omnitrack/actuators_t.hpp"
#include "omnitrack/telemetry_t.hpp"
#include "plant/lockstep.hpp"
#include "plant/sil.hpp"

namespace plant
{

namespace
{

constexpr std::uint32_t kSync = 0xEDA1DA01u; // an LCM log event's first word
constexpr std::size_t kHead = 28;            // sync, eventnum, timestamp, channel and data lengths
// Every message of the run's channels opens with its fingerprint, utime and session (hil/msg).
constexpr std::size_t kSessionAt = 16;

std::uint64_t be(const std::uint8_t *p, int bytes)
{
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i)
        v = (v << 8) | p[i];
    return v;
}

struct Event {
    std::int64_t timestamp;
    std::string_view channel;
    const std::uint8_t *data;
    std::uint32_t size;
};

// The log's events, read from a read-only map: lcm::LogFile copies every event, and a run's log
// holds four times the events the replay takes. A header that does not fit ends the walk, as it
// ends logs/lcmlog.py's.
class MappedLog
{
  public:
    explicit MappedLog(const std::string &path)
    {
        const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        struct stat st {
        };
        if (fd < 0 || ::fstat(fd, &st) != 0) {
            if (fd >= 0)
                ::close(fd);
            return;
        }
        size_ = static_cast<std::size_t>(st.st_size);
        if (size_ > 0) {
            // mapped in whole up front: a fault per page costs more than the walk
            void *m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
            if (m != MAP_FAILED) {
                base_ = static_cast<const std::uint8_t *>(m);
                (void)::madvise(m, size_, MADV_SEQUENTIAL);
            }
        }
        ::close(fd);
        good_ = size_ == 0 || base_ != nullptr;
    }
    ~MappedLog()
    {
        if (base_)
            ::munmap(const_cast<std::uint8_t *>(base_), size_);
    }
    MappedLog(const MappedLog &) = delete;
    MappedLog &operator=(const MappedLog &) = delete;

    bool good() const
    {
        return good_;
    }
    void rewind()
    {
        at_ = 0;
    }

    // The next event, or false at the end of the log or at a header that does not fit.
    bool next(Event &e)
    {
        if (size_ - at_ < kHead)
            return false;
        const std::uint8_t *h = base_ + at_;
        const std::uint64_t channel_len = be(h + 20, 4), data_len = be(h + 24, 4);
        if (be(h, 4) != kSync || channel_len > size_ - at_ - kHead
            || data_len > size_ - at_ - kHead - channel_len)
            return false;
        e.timestamp = static_cast<std::int64_t>(be(h + 12, 8));
        e.channel = std::string_view(reinterpret_cast<const char *>(h + kHead), channel_len);
        e.data = h + kHead + channel_len;
        e.size = static_cast<std::uint32_t>(data_len);
        at_ += kHead + channel_len + data_len;
        return true;
    }

  private:
    const std::uint8_t *base_ = nullptr;
    std::size_t size_ = 0, at_ = 0;
    bool good_ = false;
};

// Whether a fault_t begins a firmware_kill. Read field by field within its size: lcm-gen's C++
// decoder sizes a string from the message before it checks it against the body.
bool firmware_killed(const Event &e)
{
    constexpr std::size_t kKindAt = 28; // fingerprint, utime, session, seq
    static constexpr char kKind[] = "firmware_kill";
    if (e.size < kKindAt + 4)
        return false;
    const std::uint64_t len = be(e.data + kKindAt, 4); // with its terminating NUL
    const std::size_t end = kKindAt + 4 + sizeof kKind;
    return len == sizeof kKind && e.size >= end + 1
           && std::memcmp(e.data + kKindAt + 4, kKind, sizeof kKind) == 0 && e.data[end] != 0; // active
}

// One kind of reply, as a file of its messages one after another, each as it was encoded (all
// of one fixed size): the scorer reads the file as one array, with no walk of a log.
class Records
{
  public:
    Records(const std::string &path, int size) : size_(static_cast<unsigned>(size))
    {
        file_ = std::fopen(path.c_str(), "wbe");
        if (file_ == nullptr)
            return;
        buffer_.resize(1 << 22);
        std::setvbuf(file_, buffer_.data(), _IOFBF, buffer_.size());
        __fsetlocking(file_, FSETLOCKING_BYCALLER); // one thread writes it
    }
    ~Records()
    {
        (void)close();
    }
    Records(const Records &) = delete;
    Records &operator=(const Records &) = delete;

    bool good() const
    {
        return file_ != nullptr && good_;
    }
    // A message of another size than the type's is no message of it: the replay fails.
    void write(const std::uint8_t *data, unsigned size)
    {
        good_ = good_ && size == size_ && std::fwrite(data, 1, size, file_) == size;
    }
    bool close()
    {
        if (file_ == nullptr)
            return false;
        good_ = std::fclose(file_) == 0 && good_;
        file_ = nullptr;
        return good_;
    }

  private:
    std::FILE *file_ = nullptr;
    std::vector<char> buffer_;
    unsigned size_;
    bool good_ = true;
};

// The bench's configuration of a run: its first RUN, PATH and PLAN of the session, wherever the
// log holds them (data nullptr where it holds none). The bench sends the same bytes again until
// step 0 is answered, and the plant steps only once the firmware holds them (its FACTS), so they
// are what the firmware held at step 0, whatever the log's order. A message that the plant read
// late (its LCM socket behind the bus, a datagram lost) is still found.
struct Configuration {
    Event path{}, plan{}, run{};

    // The message of an input's kind; nullptr for the samples, which configure nothing.
    Event *of(sil::In kind)
    {
        switch (kind) {
        case sil::In::kRun:
            return &run;
        case sil::In::kPath:
            return &path;
        case sil::In::kPlan:
            return &plan;
        case sil::In::kSensors:
            break;
        }
        return nullptr;
    }
    bool whole() const
    {
        return run.data != nullptr && path.data != nullptr && plan.data != nullptr;
    }
};

template <class Ours, class InputOf>
Configuration first_configuration(MappedLog &src, const Ours &ours, const InputOf &input_of)
{
    Configuration c;
    Event e{};
    sil::In kind{};
    while (!c.whole() && src.next(e)) {
        Event *slot = input_of(e.channel, kind) ? c.of(kind) : nullptr;
        if (slot != nullptr && slot->data == nullptr && ours(e))
            *slot = e;
    }
    return c;
}

bool same(const Event &a, const Event &b)
{
    return b.data != nullptr && a.size == b.size && std::memcmp(a.data, b.data, a.size) == 0;
}

} // namespace

int run_replay(const std::string &in, const std::string &out, const std::string &prefix,
               std::uint64_t session)
{
    MappedLog src(in);
    if (!src.good()) {
        std::fprintf(stderr, "error: cannot read the log %s\n", in.c_str());
        return kLogError;
    }
    Event e{};
    Records telemetry(out + "/" + kTelemetryFile, omnitrack::telemetry_t().getEncodedSize());
    Records actuators(out + "/" + kActuatorsFile, omnitrack::actuators_t().getEncodedSize());
    if (!telemetry.good() || !actuators.good()) {
        std::fprintf(stderr, "error: cannot write the replay's records in %s\n", out.c_str());
        return kLogError;
    }
    bool replied = false; // the firmware answered the input just handed over
    sil::pin_session(session);
    if (!sil::start([&](const char *suffix, const std::uint8_t *data, unsigned size) {
            if (std::strcmp(suffix, "FACTS") == 0)
                return; // the build's facts: the bench checked them before the run
            if (std::strcmp(suffix, "ACTUATORS") == 0) {
                replied = true;
                actuators.write(data, size);
            } else {
                telemetry.write(data, size);
            }
        }))
        return kSilError;
    const std::string run = prefix + "RUN", path = prefix + "PATH", plan = prefix + "PLAN",
                      sensors = prefix + "SENSORS", fault = prefix + "FAULT";
    // The input a channel carries to the firmware; false for one the replay does not hand over.
    const auto input_of = [&](std::string_view channel, sil::In &kind) {
        if (channel == run)
            kind = sil::In::kRun;
        else if (channel == path)
            kind = sil::In::kPath;
        else if (channel == plan)
            kind = sil::In::kPlan;
        else if (channel == sensors)
            kind = sil::In::kSensors;
        else
            return false;
        return true;
    };
    const auto ours = [&](const Event &ev) {
        return ev.size >= kSessionAt + 8 && be(ev.data + kSessionAt, 8) == session;
    };
    // The configuration the firmware held at step 0 goes first (plant/replay.hpp).
    Configuration config = first_configuration(src, ours, input_of);
    src.rewind();
    for (const sil::In kind : { sil::In::kPath, sil::In::kPlan, sil::In::kRun }) {
        const Event *c = config.of(kind);
        if (c->data != nullptr)
            (void)sil::deliver(kind, c->data, c->size);
    }
    bool answered = false;          // the firmware answered a sample
    std::vector<std::uint8_t> held; // the last sample before it did
    sil::In kind{};
    while (src.next(e)) {
        const bool is_fault = e.channel == fault;
        if (!(is_fault || input_of(e.channel, kind)) || !ours(e))
            continue;
        if (is_fault) {
            if (firmware_killed(e))
                break; // the SIL firmware is killed here and stays down
            continue;
        }
        const Event *first = config.of(kind);
        if (first != nullptr && same(e, *first))
            continue; // a repeat of what the firmware holds: the bench's, until the run started
        // The firmware answers no sample before its configuration, and the log holds each
        // message when the plant sent or received it, not when the firmware did: the bench's
        // RUN may reach the firmware before a step-0 sample that the log holds before it. So
        // until the firmware has answered a sample, the last one is handed over again after
        // each RUN (a RUN it refuses configures nothing).
        replied = false;
        bool stopped = sil::deliver(kind, e.data, e.size);
        if (kind == sil::In::kRun && !answered && !held.empty() && !stopped)
            stopped = sil::deliver(sil::In::kSensors, held.data(), static_cast<unsigned>(held.size()));
        answered = answered || replied;
        if (kind == sil::In::kSensors && !answered)
            held.assign(e.data, e.data + e.size);
        if (stopped)
            break;
    }
    sil::stop();
    if (!telemetry.close() || !actuators.close()) {
        std::fprintf(stderr, "error: cannot write the replay's records in %s\n", out.c_str());
        return kLogError;
    }
    std::fprintf(stderr, "replayed %s %016llx\n", prefix.c_str(), static_cast<unsigned long long>(session));
    return kOk;
}

} // namespace plant

#include "plant/log_writer.hpp"

#include <cstdio>
#include <cstring>
#include <pthread.h>
#include <sched.h>
#include <stdio_ext.h>

namespace plant
{

namespace
{

// A block holds events as: utime (8 bytes), channel length and data length (4 each), channel,
// data. A block goes to the thread once it passes this size.
constexpr std::size_t kBlockBytes = 1 << 18;
// Blocks the thread may have waiting before the loop waits for it (a slow disk).
constexpr std::size_t kMaxWaiting = 64;
constexpr std::size_t kSlackBytes = 4096; // past kBlockBytes, for the event that fills a block

struct EventHead {
    std::int64_t utime;
    std::uint32_t channel_len;
    std::uint32_t data_len;
};

} // namespace

LogWriter::LogWriter(const std::string &path) : file_(std::make_unique<lcm::LogFile>(path, "w"))
{
    if (!file_->good())
        return;
    // Large writes; only the thread touches the stream, so its calls need no lock. The buffer is
    // ours: glibc ignores the size given with a null one and writes in 4 kB pieces.
    stream_buffer_.resize(kStreamBytes);
    std::setvbuf(file_->getFilePtr(), stream_buffer_.data(), _IOFBF, stream_buffer_.size());
    __fsetlocking(file_->getFilePtr(), FSETLOCKING_BYCALLER);
    block_.resize(kBlockBytes + kSlackBytes);
    thread_ = std::thread(&LogWriter::run, this);
    // The bench pins the lock-step loop to a core; the writing may use any, so that it does not
    // take the loop's time where another core is free.
    cpu_set_t any;
    CPU_ZERO(&any);
    const unsigned cores = std::thread::hardware_concurrency();
    for (unsigned c = 0; c < cores && c < CPU_SETSIZE; ++c)
        CPU_SET(c, &any);
    (void)pthread_setaffinity_np(thread_.native_handle(), sizeof any, &any); // best effort
    (void)pthread_setname_np(thread_.native_handle(), "plant-log");
}

LogWriter::~LogWriter()
{
    close();
}

bool LogWriter::close()
{
    if (!thread_.joinable())
        return !failed();
    {
        std::lock_guard<std::mutex> lock(mutex_);
        if (used_ > 0)
            full_.emplace_back(std::move(block_), used_);
        used_ = 0;
        closing_ = true;
    }
    ready_.notify_one();
    thread_.join();
    file_.reset(); // fclose
    return !failed();
}

void LogWriter::record(std::int64_t utime, const std::string &channel, const void *data, unsigned size)
{
    const EventHead head = { utime, static_cast<std::uint32_t>(channel.size()), size };
    // The block is sized once and filled up to used_: no resize, and no zeroing, per event.
    const std::size_t n = sizeof head + channel.size() + size;
    if (used_ + n > block_.size())
        block_.resize(used_ + n); // an event longer than the slack (a long PATH)
    std::uint8_t *p = block_.data() + used_;
    std::memcpy(p, &head, sizeof head);
    std::memcpy(p + sizeof head, channel.data(), channel.size());
    if (size > 0)
        std::memcpy(p + sizeof head + channel.size(), data, size);
    used_ += n;
    if (used_ >= kBlockBytes)
        hand_over();
}

void LogWriter::flush()
{
    if (used_ > 0)
        hand_over();
}

void LogWriter::hand_over()
{
    std::vector<std::uint8_t> next;
    {
        std::unique_lock<std::mutex> lock(mutex_);
        drained_.wait(lock, [this] { return full_.size() < kMaxWaiting; });
        full_.emplace_back(std::move(block_), used_);
        if (!spare_.empty()) {
            next = std::move(spare_.back());
            spare_.pop_back();
        }
    }
    ready_.notify_one();
    if (next.size() < kBlockBytes + kSlackBytes)
        next.resize(kBlockBytes + kSlackBytes); // a new block, zeroed once
    block_ = std::move(next);
    used_ = 0;
}

void LogWriter::write_block(const std::vector<std::uint8_t> &block, std::size_t used)
{
    lcm::LogEvent ev;
    std::size_t at = 0;
    while (at < used) {
        EventHead head;
        std::memcpy(&head, block.data() + at, sizeof head);
        at += sizeof head;
        ev.timestamp = head.utime;
        ev.channel.assign(reinterpret_cast<const char *>(block.data() + at), head.channel_len);
        at += head.channel_len;
        ev.datalen = head.data_len;
        ev.data = const_cast<std::uint8_t *>(block.data() + at);
        at += head.data_len;
        if (file_->writeEvent(&ev) != 0)
            failed_.store(true, std::memory_order_relaxed);
    }
}

void LogWriter::run()
{
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
        ready_.wait(lock, [this] { return closing_ || !full_.empty(); });
        if (full_.empty())
            break; // closing, and all written
        auto [block, used] = std::move(full_.front());
        full_.pop_front();
        lock.unlock();
        write_block(block, used);
        lock.lock();
        // Caught up: the file holds all that was handed over, for a reader during the run.
        if (full_.empty() && std::fflush(file_->getFilePtr()) != 0)
            failed_.store(true, std::memory_order_relaxed);
        if (spare_.size() < 4)
            spare_.push_back(std::move(block));
        drained_.notify_one();
    }
    lock.unlock();
    if (std::fflush(file_->getFilePtr()) != 0)
        failed_.store(true, std::memory_order_relaxed);
}

} // namespace plant

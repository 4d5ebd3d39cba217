// The run's LCM log, written by a thread of its own: the lock-step loop copies each event into
// a block, and the thread hands the full blocks to lcm's LogFile, in the order they were recorded.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <lcm/lcm-cpp.hpp>

namespace plant
{

class LogWriter
{
  public:
    // Opens the log for writing; good() says whether it could.
    explicit LogWriter(const std::string &path);
    // Writes what is still queued and closes the log: every exit keeps what was recorded.
    ~LogWriter();
    // The same, at a chosen point; false if any write failed. Nothing may be recorded after it.
    bool close();
    LogWriter(const LogWriter &) = delete;
    LogWriter &operator=(const LogWriter &) = delete;

    bool good() const
    {
        return file_ && file_->good();
    }
    // Queues one event; the channel and the data are copied.
    void record(std::int64_t utime, const std::string &channel, const void *data, unsigned size);
    // Hands the current block to the thread now (so that the file follows the run closely).
    void flush();
    // A write has failed: the log is incomplete.
    bool failed() const
    {
        return failed_.load(std::memory_order_relaxed);
    }

  private:
    void hand_over();
    void write_block(const std::vector<std::uint8_t> &block, std::size_t used);
    void run();

    static constexpr std::size_t kStreamBytes = 1 << 20;
    std::vector<char>
        stream_buffer_; // the stream's, alive until the file is closed: declared first, destroyed last
    std::unique_ptr<lcm::LogFile> file_;
    std::vector<std::uint8_t> block_; // being filled by the loop, up to used_
    std::size_t used_ = 0;
    std::vector<std::vector<std::uint8_t>> spare_;
    std::deque<std::pair<std::vector<std::uint8_t>, std::size_t>>
        full_; // waiting for the thread, with their used bytes
    std::mutex mutex_;
    std::condition_variable ready_;   // a block is waiting, or closing
    std::condition_variable drained_; // the thread took a block
    bool closing_ = false;
    std::atomic<bool> failed_{ false };
    std::thread thread_;
};

} // namespace plant

// The plant's CAN connection in a CAN run: an SLCAN client of the firmware's device on
// 127.0.0.1, or a SocketCAN socket. Frames use the firmware's own SLCAN and CRC code, and every
// frame seen is written to a candump log (can-utils -L format).
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

extern "C" {
#include "ot_can_frame.h"
#include "ot_slcan.h"
}

namespace plant
{

class CanPort
{
  public:
    // spec: "slcan:127.0.0.1:PORT" or "socketcan:IFACE". Empty on success, else the cause.
    static std::unique_ptr<CanPort> open(const std::string &spec, const std::string &log_path,
                                         std::string *err);
    ~CanPort();
    CanPort(const CanPort &) = delete;
    CanPort &operator=(const CanPort &) = delete;

    int fd() const
    {
        return fd_;
    }
    bool send(const ot_can_frame_t &f);
    // Reads what is waiting; appends each complete frame. False if the connection failed.
    bool receive(std::vector<ot_can_frame_t> &out);
    std::uint32_t refused_lines() const
    {
        return parser_.refused;
    }
    bool log_failed() const
    {
        return log_failed_;
    }

  private:
    CanPort() = default;
    void log(const ot_can_frame_t &f);
    int fd_ = -1;
    bool socketcan_ = false;
    std::string iface_ = "slcan0";
    ot_slcan_parser_t parser_{};
    std::FILE *log_ = nullptr;
    bool log_failed_ = false;
};

} // namespace plant

#include "plant/can_port.hpp"

#include <arpa/inet.h>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <thread>
#include <unistd.h>

#include <linux/can.h>
#include <net/if.h>
#include <sys/ioctl.h>

namespace plant
{

std::unique_ptr<CanPort> CanPort::open(const std::string &spec, const std::string &log_path, std::string *err)
{
    std::unique_ptr<CanPort> p(new CanPort());
    ot_slcan_init(&p->parser_);
    if (spec.rfind("slcan:", 0) == 0) {
        const std::string rest = spec.substr(6);
        const auto colon = rest.rfind(':');
        const std::string host = rest.substr(0, colon);
        char *end = nullptr;
        const long port = colon == std::string::npos ? -1 : std::strtol(rest.c_str() + colon + 1, &end, 10);
        sockaddr_in addr{};
        addr.sin_family = AF_INET;
        // Loopback only: a bench run never reaches another machine.
        if (port < 1 || port > 65535 || *end != '\0' || inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1
            || (ntohl(addr.sin_addr.s_addr) >> 24) != 127) {
            *err = "--can slcan:127.x.x.x:PORT expected, got '" + spec + "'";
            return nullptr;
        }
        addr.sin_port = htons(static_cast<std::uint16_t>(port));
        // The device may still be starting: try for a few seconds.
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
        for (;;) {
            p->fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
            if (p->fd_ >= 0 && ::connect(p->fd_, reinterpret_cast<sockaddr *>(&addr), sizeof addr) == 0)
                break;
            const int why = errno;
            if (p->fd_ >= 0)
                ::close(p->fd_);
            p->fd_ = -1;
            if (std::chrono::steady_clock::now() > deadline) {
                *err = "cannot connect to the SLCAN device at " + rest + ": " + std::strerror(why);
                return nullptr;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        const int one = 1;
        ::setsockopt(p->fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        const char open_cmd[] = "C\rS8\rO\r"; // as python-can's slcan opens a channel at 1 Mbit/s
        if (::send(p->fd_, open_cmd, sizeof open_cmd - 1, MSG_NOSIGNAL)
            != static_cast<ssize_t>(sizeof open_cmd - 1)) {
            *err = "cannot write to the SLCAN device";
            return nullptr;
        }
    } else if (spec.rfind("socketcan:", 0) == 0) {
        p->socketcan_ = true;
        p->iface_ = spec.substr(10);
        p->fd_ = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
        ifreq ifr{};
        std::snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", p->iface_.c_str());
        sockaddr_can addr{};
        addr.can_family = AF_CAN;
        if (p->fd_ < 0 || p->iface_.empty() || p->iface_.size() >= IFNAMSIZ
            || ::ioctl(p->fd_, SIOCGIFINDEX, &ifr) != 0) {
            *err = "no CAN interface '" + p->iface_ + "'";
            return nullptr;
        }
        addr.can_ifindex = ifr.ifr_ifindex;
        if (::bind(p->fd_, reinterpret_cast<sockaddr *>(&addr), sizeof addr) != 0) {
            *err = "cannot bind to '" + p->iface_ + "': " + std::strerror(errno);
            return nullptr;
        }
    } else {
        *err = "--can needs slcan:127.0.0.1:PORT or socketcan:IFACE, got '" + spec + "'";
        return nullptr;
    }
    if (!log_path.empty()) {
        p->log_ = std::fopen(log_path.c_str(), "w");
        if (!p->log_) {
            *err = "cannot write the CAN log " + log_path;
            return nullptr;
        }
        std::setvbuf(p->log_, nullptr, _IOFBF, 1 << 20);
    }
    return p;
}

CanPort::~CanPort()
{
    if (log_ && std::fclose(log_) != 0)
        log_failed_ = true;
    if (fd_ >= 0)
        ::close(fd_);
}

void CanPort::log(const ot_can_frame_t &f)
{
    if (!log_)
        return;
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                        std::chrono::system_clock::now().time_since_epoch())
                        .count();
    char line[64];
    int n = std::snprintf(line, sizeof line, "(%lld.%06lld) %s %03X#", static_cast<long long>(us / 1000000),
                          static_cast<long long>(us % 1000000), iface_.c_str(), f.id);
    for (unsigned k = 0; k < f.len && n + 3 < static_cast<int>(sizeof line); ++k)
        n += std::snprintf(line + n, sizeof line - static_cast<size_t>(n), "%02X", f.data[k]);
    line[n++] = '\n';
    if (std::fwrite(line, 1, static_cast<size_t>(n), log_) != static_cast<size_t>(n))
        log_failed_ = true;
}

bool CanPort::send(const ot_can_frame_t &f)
{
    log(f);
    if (socketcan_) {
        can_frame cf{};
        cf.can_id = f.id;
        cf.can_dlc = f.len;
        std::memcpy(cf.data, f.data, f.len);
        return ::write(fd_, &cf, sizeof cf) == static_cast<ssize_t>(sizeof cf);
    }
    char text[OT_SLCAN_FRAME_TEXT_MAX];
    const size_t n = ot_slcan_format(&f, text, sizeof text);
    return n > 0 && ::send(fd_, text, n, MSG_NOSIGNAL) == static_cast<ssize_t>(n);
}

bool CanPort::receive(std::vector<ot_can_frame_t> &out)
{
    if (socketcan_) {
        can_frame cf{};
        if (::read(fd_, &cf, sizeof cf) != static_cast<ssize_t>(sizeof cf))
            return false;
        if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0 || cf.can_dlc > 8)
            return true;
        ot_can_frame_t f{};
        f.id = static_cast<std::uint16_t>(cf.can_id & CAN_SFF_MASK);
        f.len = cf.can_dlc;
        std::memcpy(f.data, cf.data, cf.can_dlc);
        log(f);
        out.push_back(f);
        return true;
    }
    std::uint8_t buf[4096];
    const ssize_t got = ::recv(fd_, buf, sizeof buf, 0);
    if (got <= 0)
        return got < 0 && (errno == EINTR || errno == EAGAIN);
    for (ssize_t i = 0; i < got; ++i) {
        ot_can_frame_t f;
        if (ot_slcan_feed(&parser_, buf[i], &f) == OT_SLCAN_FRAME) {
            log(f);
            out.push_back(f);
        }
    }
    return true;
}

} // namespace plant

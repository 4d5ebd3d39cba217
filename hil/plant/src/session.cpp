#include "plant/session.hpp"

namespace plant
{

bool parse_session(const char *text, std::uint64_t &session)
{
    session = 0;
    if (!text)
        return true;
    int n = 0;
    for (; text[n] != '\0'; ++n) {
        const char c = text[n];
        int digit = -1;
        if (c >= '0' && c <= '9')
            digit = c - '0';
        else if (c >= 'a' && c <= 'f')
            digit = c - 'a' + 10;
        else if (c >= 'A' && c <= 'F')
            digit = c - 'A' + 10;
        if (digit < 0 || n >= 16)
            return false;
        session = (session << 4) | static_cast<std::uint64_t>(digit);
    }
    return n > 0;
}

} // namespace plant

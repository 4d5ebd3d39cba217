#include "plant/params.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <sstream>
#include <vector>

namespace plant
{
namespace
{

bool parse_double(const std::string &text, double &out)
{
    return parse_finite(text, out);
}

bool parse_list(const std::string &text, std::vector<double> &out)
{
    std::stringstream ss(text);
    std::string item;
    out.clear();
    while (std::getline(ss, item, ',')) {
        double v;
        if (!parse_double(item, v))
            return false;
        out.push_back(v);
    }
    return true;
}

using Setter = std::function<std::string(Params &, const std::string &)>;

Setter scalar(double Params::*field)
{
    return [field](Params &p, const std::string &v) -> std::string {
        if (!parse_double(v, p.*field))
            return "not a finite number: '" + v + "'";
        return "";
    };
}

Setter integer(int Params::*field)
{
    return [field](Params &p, const std::string &v) -> std::string {
        double d;
        if (!parse_double(v, d) || d != std::floor(d) || std::fabs(d) > 2e9)
            return "not an integer: '" + v + "'";
        p.*field = static_cast<int>(d);
        return "";
    };
}

Setter vector3(std::array<double, 3> Params::*field)
{
    return [field](Params &p, const std::string &v) -> std::string {
        std::vector<double> values;
        if (!parse_list(v, values) || values.size() != 3)
            return "not three numbers: '" + v + "'";
        for (int i = 0; i < 3; ++i)
            (p.*field)[i] = values[i];
        return "";
    };
}

Setter flag(bool Params::*field)
{
    return [field](Params &p, const std::string &v) -> std::string {
        double d;
        if (!parse_double(v, d) || (d != 0.0 && d != 1.0))
            return "must be 0 or 1, got '" + v + "'";
        p.*field = d == 1.0;
        return "";
    };
}

Setter seed(std::uint64_t Params::*field)
{
    return [field](Params &p, const std::string &v) -> std::string {
        char *end = nullptr;
        errno = 0;
        unsigned long long s = std::strtoull(v.c_str(), &end, 10);
        if (v.empty() || errno != 0 || *end != '\0')
            return "not a seed: '" + v + "'";
        p.*field = s;
        return "";
    };
}

// The setter of each type of hil/msg/run.toml's [[plant]].
Setter setter_real(double Params::*f)
{
    return scalar(f);
}
Setter setter_integer(int Params::*f)
{
    return integer(f);
}
Setter setter_flag(bool Params::*f)
{
    return flag(f);
}
Setter setter_vector3(std::array<double, 3> Params::*f)
{
    return vector3(f);
}
Setter setter_seed(std::uint64_t Params::*f)
{
    return seed(f);
}

const std::map<std::string, Setter> &setters()
{
#define PLANT_SETTER(type, name, check) { #name, setter_##type(&Params::name) },
    static const std::map<std::string, Setter> table = { PLANT_PARAMS(PLANT_SETTER) };
#undef PLANT_SETTER
    return table;
}

// What the plant itself refuses of each parameter (its [[plant]] check); empty if fine.
std::string check_positive(const char *name, double v)
{
    return v > 0 ? "" : std::string(name) + ": must be > 0";
}

std::string check_non_negative(const char *name, double v)
{
    return v >= 0 ? "" : std::string(name) + ": must be >= 0";
}

std::string check_non_negative(const char *name, const std::array<double, 3> &v)
{
    for (int i = 0; i < 3; ++i)
        if (!(v[i] >= 0))
            return std::string(name) + "[" + std::to_string(i) + "]: must be >= 0";
    return "";
}

std::string check_at_least_one(const char *name, int v)
{
    return v >= 1 ? "" : std::string(name) + ": must be >= 1";
}

template <typename T> std::string check_any(const char *, const T &)
{
    return "";
}

} // namespace

bool parse_finite(const std::string &text, double &out)
{
    if (text.empty())
        return false;
    char *end = nullptr;
    errno = 0;
    out = std::strtod(text.c_str(), &end);
    return errno == 0 && end == text.c_str() + text.size() && std::isfinite(out);
}

std::string set_param(Params &p, const std::string &key, const std::string &value)
{
    auto it = setters().find(key);
    if (it == setters().end())
        return "unknown parameter '" + key + "'";
    std::string err = it->second(p, value);
    return err.empty() ? err : key + ": " + err;
}

std::string validate(const Params &p)
{
#define PLANT_CHECK(type, name, check)                                                                       \
    if (std::string err = check_##check(#name, p.name); !err.empty())                                        \
        return err;
    PLANT_PARAMS(PLANT_CHECK)
#undef PLANT_CHECK
    return "";
}

} // namespace plant

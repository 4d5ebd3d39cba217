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

const std::map<std::string, Setter> &setters()
{
    static const std::map<std::string, Setter> table = {
        { "mass_kg", scalar(&Params::mass_kg) },
        { "load_mass_kg", scalar(&Params::load_mass_kg) },
        { "load_offset_m", scalar(&Params::load_offset_m) },
        { "load_angle_rad", scalar(&Params::load_angle_rad) },
        { "inertia_kgm2", scalar(&Params::inertia_kgm2) },
        { "wheel_distance_m", scalar(&Params::wheel_distance_m) },
        { "armature_resistance_ohm", scalar(&Params::armature_resistance_ohm) },
        { "back_emf_v_s_per_rad", scalar(&Params::back_emf_v_s_per_rad) },
        { "torque_constant_nm_per_a", scalar(&Params::torque_constant_nm_per_a) },
        { "gear_ratio", scalar(&Params::gear_ratio) },
        { "wheel_inertia_kgm2", scalar(&Params::wheel_inertia_kgm2) },
        { "viscous_friction_nm_s_per_rad", scalar(&Params::viscous_friction_nm_s_per_rad) },
        { "supply_voltage_v", scalar(&Params::supply_voltage_v) },
        { "wheel_radius_m", scalar(&Params::wheel_radius_m) },
        { "include_wheel_inertia",
          [](Params &p, const std::string &v) -> std::string {
              double d;
              if (!parse_double(v, d) || (d != 0.0 && d != 1.0))
                  return "must be 0 or 1, got '" + v + "'";
              p.include_wheel_inertia = d == 1.0;
              return "";
          } },
        { "coulomb_friction_n", vector3(&Params::coulomb_friction_n) },
        { "coulomb_smoothing_mps", scalar(&Params::coulomb_smoothing_mps) },
        { "control_period_s", scalar(&Params::control_period_s) },
        { "substeps", integer(&Params::substeps) },
        { "pwm_period_counts", integer(&Params::pwm_period_counts) },
        { "encoder_counts_per_rev", integer(&Params::encoder_counts_per_rev) },
        { "encoder_noise_counts", scalar(&Params::encoder_noise_counts) },
        { "seed",
          [](Params &p, const std::string &v) -> std::string {
              char *end = nullptr;
              errno = 0;
              unsigned long long s = std::strtoull(v.c_str(), &end, 10);
              if (v.empty() || errno != 0 || *end != '\0')
                  return "not a seed: '" + v + "'";
              p.seed = s;
              return "";
          } },
        { "u_limit", scalar(&Params::u_limit) },
        { "x0", vector3(&Params::x0) },
        { "v0", vector3(&Params::v0) },
        { "steps", integer(&Params::steps) },
        { "divergence_radius_m", scalar(&Params::divergence_radius_m) },
    };
    return table;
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
    struct Positive {
        const char *name;
        double value;
    };
    const Positive positive[] = {
        { "mass_kg", p.mass_kg },
        { "inertia_kgm2", p.inertia_kgm2 },
        { "wheel_distance_m", p.wheel_distance_m },
        { "armature_resistance_ohm", p.armature_resistance_ohm },
        { "gear_ratio", p.gear_ratio },
        { "supply_voltage_v", p.supply_voltage_v },
        { "wheel_radius_m", p.wheel_radius_m },
        { "control_period_s", p.control_period_s },
        { "coulomb_smoothing_mps", p.coulomb_smoothing_mps },
        { "u_limit", p.u_limit },
        { "divergence_radius_m", p.divergence_radius_m },
    };
    for (const auto &item : positive)
        if (!(item.value > 0))
            return std::string(item.name) + ": must be > 0";
    const Positive non_negative[] = {
        { "load_mass_kg", p.load_mass_kg },
        { "load_offset_m", p.load_offset_m },
        { "back_emf_v_s_per_rad", p.back_emf_v_s_per_rad },
        { "torque_constant_nm_per_a", p.torque_constant_nm_per_a },
        { "wheel_inertia_kgm2", p.wheel_inertia_kgm2 },
        { "viscous_friction_nm_s_per_rad", p.viscous_friction_nm_s_per_rad },
        { "encoder_noise_counts", p.encoder_noise_counts },
        { "coulomb_friction_n[0]", p.coulomb_friction_n[0] },
        { "coulomb_friction_n[1]", p.coulomb_friction_n[1] },
        { "coulomb_friction_n[2]", p.coulomb_friction_n[2] },
    };
    for (const auto &item : non_negative)
        if (!(item.value >= 0))
            return std::string(item.name) + ": must be >= 0";
    if (p.substeps < 1)
        return "substeps: must be >= 1";
    if (p.pwm_period_counts < 1)
        return "pwm_period_counts: must be >= 1";
    if (p.encoder_counts_per_rev < 1)
        return "encoder_counts_per_rev: must be >= 1";
    if (p.steps < 1)
        return "steps: must be >= 1";
    return "";
}

} // namespace plant

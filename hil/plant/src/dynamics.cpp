#include "plant/dynamics.hpp"

#include <cmath>

namespace plant
{
namespace
{
constexpr double kThird = M_PI / 3.0;
}

Dynamics::Dynamics(const Params &p) : p_(p)
{
    const double mass = p.mass_kg + p.load_mass_kg;
    // M_G(3,3) = I + m r0^2 (docs/paper-errata.md, erratum 3).
    m_g_ = Vec3(mass, mass, p.inertia_kgm2 + p.load_mass_kg * p.load_offset_m * p.load_offset_m).asDiagonal();
    const double l = p.wheel_distance_m, r0 = p.load_offset_m, a = p.load_angle_rad;
    k_g_torque_ << l - r0 * std::sin(a - kThird), l + r0 * std::sin(a), l - r0 * std::sin(a + kThird);
    sin_alpha_ = std::sin(a);
    cos_alpha_ = std::cos(a);
}

Dynamics::Angles Dynamics::angles(double theta) const
{
    Angles a;
    a.s = std::sin(theta);
    a.c = std::cos(theta);
    const double h = 0.5, r3 = 0.8660254037844386; // cos and sin of pi/3
    a.s_p = a.s * h + a.c * r3;
    a.c_p = a.c * h - a.s * r3;
    a.s_m = a.s * h - a.c * r3;
    a.c_m = a.c * h + a.s * r3;
    a.s_a = a.s * cos_alpha_ + a.c * sin_alpha_;
    a.c_a = a.c * cos_alpha_ - a.s * sin_alpha_;
    return a;
}

Mat3 Dynamics::kc_t(const Angles &a, double l)
{
    Mat3 k;
    k << -a.s_p, a.c_p, l, a.s, -a.c, l, -a.s_m, a.c_m, l;
    return k;
}

Mat3 Dynamics::kc_t(double theta, double l)
{
    Mat3 k;
    k << -std::sin(theta + kThird), std::cos(theta + kThird), l, std::sin(theta), -std::cos(theta), l,
        -std::sin(theta - kThird), std::cos(theta - kThird), l;
    return k;
}

Mat3 Dynamics::k_g(const Angles &a) const
{
    Mat3 k;
    k.row(0) << -a.s_p, a.s, -a.s_m;
    k.row(1) << a.c_p, -a.c, a.c_m;
    k.row(2) = k_g_torque_;
    return k;
}

Mat3 Dynamics::k_g(double theta) const
{
    return k_g(angles(theta));
}

Mat3 Dynamics::t_mat(double theta) const
{
    const Angles a = angles(theta);
    Mat3 t = Mat3::Identity();
    t(0, 2) = p_.load_offset_m * a.c_a;
    t(1, 2) = p_.load_offset_m * a.s_a;
    return t;
}

Vec3 Dynamics::rim_speeds(const State &s) const
{
    return kc_t(s(2), p_.wheel_distance_m) * s.segment<3>(3);
}

State Dynamics::derivative(const State &s, const Vec3 &u, Electrical *el) const
{
    const double thetadot = s(5);
    const Vec3 xdot = s.segment<3>(3);
    const double r = p_.wheel_radius_m, n = p_.gear_ratio;
    const double ke = p_.back_emf_v_s_per_rad, kt = p_.torque_constant_nm_per_a;
    const Angles ang = angles(s(2));

    const Mat3 kct = kc_t(ang, p_.wheel_distance_m);
    const Vec3 v = kct * xdot; // rim speeds (Eq. 1)
    const Vec3 w = v / r;      // wheel angular speeds
    const Vec3 volt = p_.supply_voltage_v * u;
    const Vec3 cur = (volt - ke * n * w) / p_.armature_resistance_ohm; // Eq. (6)
    const Vec3 f_motor = (kt * n / r) * cur;                           // Eq. (7) at the rim
    const Vec3 f_visc = (p_.viscous_friction_nm_s_per_rad / r) * w;
    Vec3 f_coul;
    for (int i = 0; i < 3; ++i)
        f_coul(i) = p_.coulomb_friction_n[i] * std::tanh(v(i) / p_.coulomb_smoothing_mps);
    const Vec3 f_wheel = f_motor - f_visc - f_coul;

    // Eq. (5): M_G T Xdd + M_G Tdot Xdot = K_G (F - F_friction); Tdot carries thetadot (erratum 2).
    const double r0 = p_.load_offset_m;
    const Vec3 tdot_xdot(-r0 * ang.s_a * thetadot * thetadot, r0 * ang.c_a * thetadot * thetadot, 0.0);
    const Mat3 kg = k_g(ang);
    Mat3 t = Mat3::Identity();
    t(0, 2) = r0 * ang.c_a;
    t(1, 2) = r0 * ang.s_a;
    Mat3 mass = m_g_ * t;
    Vec3 rhs = kg * f_wheel - m_g_ * tdot_xdot;
    if (p_.include_wheel_inertia) {
        // Each wheel's inertia J resists rim acceleration vdot = K_C^T Xdd + Kdot_C^T Xdot.
        const double jr2 = p_.wheel_inertia_kgm2 / (r * r);
        Mat3 kct_dot;
        kct_dot << -ang.c_p, -ang.s_p, 0.0, ang.c, ang.s, 0.0, -ang.c_m, -ang.s_m, 0.0;
        mass += jr2 * kg * kct;
        rhs -= jr2 * kg * (thetadot * kct_dot) * xdot;
    }

    State d;
    d.segment<3>(0) = xdot;
    d.segment<3>(3) = mass.inverse() * rhs;
    d.segment<3>(6) = w;
    d(9 + kElectrical) = volt.dot(cur);
    d(9 + kJoule) = p_.armature_resistance_ohm * cur.squaredNorm();
    d(9 + kBackEmf) = ke * n * w.dot(cur);
    d(9 + kMotorMech) = f_motor.dot(v);
    d(9 + kViscous) = f_visc.dot(v);
    d(9 + kCoulomb) = f_coul.dot(v);
    if (el) {
        el->voltage = volt;
        el->current = cur;
    }
    return d;
}

State Dynamics::rk4(const State &s, const Vec3 &u, double h) const
{
    const State k1 = derivative(s, u);
    const State k2 = derivative(s + 0.5 * h * k1, u);
    const State k3 = derivative(s + 0.5 * h * k2, u);
    const State k4 = derivative(s + h * k3, u);
    return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

double Dynamics::kinetic_energy(const State &s) const
{
    const Vec3 xg_dot = t_mat(s(2)) * s.segment<3>(3); // Eq. (2)
    double ke = 0.5 * xg_dot.dot(m_g_ * xg_dot);
    if (p_.include_wheel_inertia) {
        const Vec3 w = rim_speeds(s) / p_.wheel_radius_m;
        ke += 0.5 * p_.wheel_inertia_kgm2 * w.squaredNorm();
    }
    return ke;
}

State initial_state(const Params &p)
{
    State s = State::Zero();
    for (int i = 0; i < 3; ++i) {
        s(i) = p.x0[i];
        s(3 + i) = p.v0[i];
    }
    return s;
}

} // namespace plant

#include "plant/dynamics.hpp"

#include <cmath>

namespace plant
{
namespace
{
constexpr double kThird = M_PI / 3.0;
}

Conditions Conditions::nominal(const Params &p)
{
    Conditions c;
    c.supply_voltage_v = p.supply_voltage_v;
    return c;
}

bool Conditions::operator==(const Conditions &o) const
{
    return supply_voltage_v == o.supply_voltage_v && extra_mass_kg == o.extra_mass_kg && grip == o.grip
           && locked == o.locked;
}

// A locked wheel's contact holds the body along that wheel's rim direction. Its force is
// solved at every evaluation so that the rim speed obeys dv/dt = -v / tau, with tau the RK4
// substep h: RK4 multiplies v by R(-h / tau) = R(-1) = 0.375 per substep (stable up to
// h / tau = 2.78, a margin of 2.8 for the rest of the dynamics), 0.02 per 1 ms period at 4
// substeps. Since the force also cancels every other rim acceleration, a steady load leaves
// no steady speed. A stiffer lock would take RK4 out of its stability region; a softer one
// lets the wheel creep longer after the lock begins.
Dynamics::Dynamics(const Params &p)
    : p_(p), cond_(Conditions::nominal(p)), lock_rate_(p.substeps / p.control_period_s)
{
    const double mass = p.mass_kg + p.load_mass_kg;
    // M_G(3,3) = I + m r0^2 (docs/paper-errata.md, erratum 3).
    m_g_ = Vec3(mass, mass, p.inertia_kgm2 + p.load_mass_kg * p.load_offset_m * p.load_offset_m).asDiagonal();
    const double l = p.wheel_distance_m, r0 = p.load_offset_m, a = p.load_angle_rad;
    k_g_torque_ << l - r0 * std::sin(a - kThird), l + r0 * std::sin(a), l - r0 * std::sin(a + kThird);
    sin_alpha_ = std::sin(a);
    cos_alpha_ = std::cos(a);
}

void Dynamics::set_conditions(const Conditions &c)
{
    cond_ = c;
    any_locked_ = c.locked[0] || c.locked[1] || c.locked[2];
    // A mass carried at C adds to the translational terms of M_G; it would also move G towards
    // C and add to the inertia about G, which a load step of a few tens of kg on a 46 kg robot
    // changes by less than its own uncertainty: the fault keeps r0 and I.
    const double mass = p_.mass_kg + p_.load_mass_kg + c.extra_mass_kg;
    m_g_(0, 0) = mass;
    m_g_(1, 1) = mass;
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

Vec3 Dynamics::lock_forces(const Mat3 &mass_inv, const Mat3 &kct, const Mat3 &kg, const Vec3 &rhs,
                           const Vec3 &v, const Vec3 &kct_dot_xdot) const
{
    // Rim accelerations vdot = K_C^T Xdd + Kdot_C^T Xdot with Xdd = mass^-1 (rhs + K_G f_lock):
    // solve the locked rows for the target, f_lock = 0 for the others.
    const Vec3 free = kct * (mass_inv * rhs) + kct_dot_xdot;
    const Mat3 g = kct * mass_inv * kg;
    Mat3 a = Mat3::Zero();
    Vec3 b = Vec3::Zero();
    for (int i = 0; i < 3; ++i) {
        if (!cond_.locked[i]) {
            a(i, i) = 1.0;
            continue;
        }
        for (int j = 0; j < 3; ++j)
            if (cond_.locked[j])
                a(i, j) = g(i, j);
        b(i) = -lock_rate_ * v(i) - free(i);
    }
    return a.partialPivLu().solve(b);
}

State Dynamics::derivative(const State &s, const Drive &drive, Electrical *el) const
{
    const double thetadot = s(5);
    const Vec3 xdot = s.segment<3>(3);
    const double r = p_.wheel_radius_m, n = p_.gear_ratio;
    const double ke = p_.back_emf_v_s_per_rad, kt = p_.torque_constant_nm_per_a;
    const Angles ang = angles(s(2));

    const Mat3 kct = kc_t(ang, p_.wheel_distance_m);
    const Vec3 v = kct * xdot; // rim speeds of the body at the wheels (Eq. 1)
    Vec3 v_wheel = v;          // what each wheel turns at: a locked one does not
    for (int i = 0; i < 3; ++i)
        if (cond_.locked[i])
            v_wheel(i) = 0.0;
    const Vec3 w = v_wheel / r; // wheel angular speeds
    const Vec3 volt = cond_.supply_voltage_v * drive.u;
    const Vec3 cur_on = (volt - ke * n * w) / p_.armature_resistance_ohm; // Eq. (6), while conducting
    const Vec3 cur = drive.conduction.cwiseProduct(cur_on);               // averaged over the PWM period
    const Vec3 f_motor = (kt * n / r) * cur;                              // Eq. (7) at the rim
    const Vec3 f_visc = (p_.viscous_friction_nm_s_per_rad / r) * w;
    Vec3 f_coul;
    for (int i = 0; i < 3; ++i)
        f_coul(i) = p_.coulomb_friction_n[i] * std::tanh(v_wheel(i) / p_.coulomb_smoothing_mps);
    const Vec3 f_net = f_motor - f_visc - f_coul;
    // A slipping contact passes on only part of the net force; a locked wheel's force is the lock's.
    Vec3 f_wheel = cond_.grip.cwiseProduct(f_net);
    for (int i = 0; i < 3; ++i)
        if (cond_.locked[i])
            f_wheel(i) = 0.0;

    // Eq. (5): M_G T Xdd + M_G Tdot Xdot = K_G (F - F_friction); Tdot carries thetadot (erratum 2).
    const double r0 = p_.load_offset_m;
    const Vec3 tdot_xdot(-r0 * ang.s_a * thetadot * thetadot, r0 * ang.c_a * thetadot * thetadot, 0.0);
    const Mat3 kg = k_g(ang);
    Mat3 t = Mat3::Identity();
    t(0, 2) = r0 * ang.c_a;
    t(1, 2) = r0 * ang.s_a;
    Mat3 mass = m_g_ * t;
    Vec3 rhs = kg * f_wheel - m_g_ * tdot_xdot;
    Mat3 kct_dot;
    kct_dot << -ang.c_p, -ang.s_p, 0.0, ang.c, ang.s, 0.0, -ang.c_m, -ang.s_m, 0.0;
    if (p_.include_wheel_inertia) {
        // Each wheel's inertia J resists rim acceleration vdot = K_C^T Xdd + Kdot_C^T Xdot.
        const double jr2 = p_.wheel_inertia_kgm2 / (r * r);
        mass += jr2 * kg * kct;
        rhs -= jr2 * kg * (thetadot * kct_dot) * xdot;
    }
    const Mat3 mass_inv = mass.inverse();
    if (any_locked_) {
        const Vec3 f_lock = lock_forces(mass_inv, kct, kg, rhs, v, (thetadot * kct_dot) * xdot);
        f_wheel += f_lock;
        rhs += kg * f_lock;
    }

    State d;
    d.segment<3>(0) = xdot;
    d.segment<3>(3) = mass_inv * rhs;
    d.segment<3>(6) = w;
    d(9 + kElectrical) = volt.dot(cur);
    // Joule heat while conducting, R i_on^2 for that fraction: R i . i_on.
    d(9 + kJoule) = p_.armature_resistance_ohm * cur.dot(cur_on);
    d(9 + kBackEmf) = ke * n * w.dot(cur);
    d(9 + kMotorMech) = f_motor.dot(v_wheel);
    d(9 + kViscous) = f_visc.dot(v_wheel);
    d(9 + kCoulomb) = f_coul.dot(v_wheel);
    // What the wheels' net force does, less what reaches the body: lost at the contacts.
    d(9 + kContact) = f_net.dot(v_wheel) - f_wheel.dot(v);
    if (el) {
        el->voltage = volt;
        el->current = cur;
    }
    return d;
}

State Dynamics::rk4(const State &s, const Drive &u, double h) const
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

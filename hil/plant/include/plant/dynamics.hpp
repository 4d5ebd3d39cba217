// The robot of Eq. (3)-(10): a rigid body with its centre of gravity G offset from the
// geometric centre C, driven by three DC motors through omni wheels, stepped with RK4.
#pragma once

#include <array>

#include <Eigen/Dense>

#include "plant/params.hpp"

namespace plant
{

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Integrated quantities besides the pose. Electrical energy splits as
//   E_electrical = E_joule + E_back_emf                      (armature circuit, Eq. 6)
// and the shaft delivers E_motor_mech = (k_t / k_e) E_back_emf: with k_e != k_t (Table 3)
// the model's conversion is not power-preserving, and the mismatch is kept visible.
//   E_motor_mech = dKE + E_viscous + E_coulomb + E_contact   (mechanics, Eq. 3, 7)
// E_contact is what a slipping or locked wheel's contact absorbs (fault injection); 0 otherwise.
enum Energy { kElectrical, kJoule, kBackEmf, kMotorMech, kViscous, kCoulomb, kContact, kEnergyCount };

constexpr int kStateSize = 9 + kEnergyCount;
using State = Eigen::Matrix<double, kStateSize, 1>;
// Layout: [0,3) pose X_C, [3,6) velocity Xdot_C, [6,9) wheel angles, then the energies.

struct Electrical {
    Vec3 voltage; // V
    Vec3 current; // A
};

// What the bridges apply to each motor, averaged over one PWM period (firmware/include/ot_board.h):
// the normalised voltage u, and the fraction of the period the armature circuit conducts:
// 1 for a driven bridge (direction +-1), 0 coasting (every switch open: no current),
// compare / period braking (both low sides on: the motor is shorted for that part of the cycle).
struct Drive {
    Vec3 u = Vec3::Zero();
    Vec3 conduction = Vec3::Ones();

    Drive() = default;
    explicit Drive(const Vec3 &u_driven) : u(u_driven) {}
};

// The robot's condition where the fault injection changes it (plant/faults.hpp); nominal()
// is the healthy robot, and with it the model is exactly Eq. (3)-(10).
struct Conditions {
    double supply_voltage_v = 12.0;
    double extra_mass_kg = 0.0;   // carried at C: adds to the translational mass only
    Vec3 grip = Vec3::Ones();     // fraction of each wheel's net rim force the contact transmits
    std::array<bool, 3> locked{}; // a stalled wheel: its shaft does not turn

    static Conditions nominal(const Params &p);
    bool operator==(const Conditions &o) const;
};

class Dynamics
{
  public:
    explicit Dynamics(const Params &p);

    // d/dt of the state for the bridges' drive (|u| already limited); fills `el` if given.
    State derivative(const State &s, const Drive &d, Electrical *el = nullptr) const;

    // One RK4 step of length h with the drive held (zero-order hold, as the PWM does).
    State rk4(const State &s, const Drive &d, double h) const;

    // The conditions from now on (a fault window begins or ends).
    void set_conditions(const Conditions &c);
    const Conditions &conditions() const
    {
        return cond_;
    }
    // Rate at which a locked wheel's rim speed is driven to 0, 1/s (dynamics.cpp says why).
    double lock_rate() const
    {
        return lock_rate_;
    }

    // Kinetic energy of the model: 1/2 Xdot_G^T M_G Xdot_G (+ 1/2 J sum w^2 with wheel inertia).
    double kinetic_energy(const State &s) const;

    // Rim speeds v = K_C^T(theta) Xdot_C (Eq. 1).
    Vec3 rim_speeds(const State &s) const;

    static Mat3 kc_t(double theta, double l);
    Mat3 k_g(double theta) const;
    Mat3 t_mat(double theta) const;

    const Params &params() const
    {
        return p_;
    }

  private:
    // sin and cos of theta, theta +- pi/3 and theta + alpha, from one sincos.
    struct Angles {
        double s, c, s_p, c_p, s_m, c_m, s_a, c_a;
    };
    Angles angles(double theta) const;
    static Mat3 kc_t(const Angles &a, double l);
    Mat3 k_g(const Angles &a) const;

    // The rim forces of locked wheels that make each one's rim acceleration -lock_rate * v.
    Vec3 lock_forces(const Mat3 &mass_inv, const Mat3 &kct, const Mat3 &kg, const Vec3 &rhs, const Vec3 &v,
                     const Vec3 &kct_dot_xdot) const;

    Params p_;
    Conditions cond_;
    bool any_locked_ = false;
    double lock_rate_;
    Mat3 m_g_;
    Eigen::RowVector3d k_g_torque_; // third row of K_G: constant, set by l, r0 and alpha
    double sin_alpha_, cos_alpha_;
};

State initial_state(const Params &p);

} // namespace plant

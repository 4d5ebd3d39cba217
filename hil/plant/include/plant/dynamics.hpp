// The robot of Eq. (3)-(10): a rigid body with its centre of gravity G offset from the
// geometric centre C, driven by three DC motors through omni wheels, stepped with RK4.
#pragma once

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
//   E_motor_mech = dKE + E_viscous + E_coulomb               (mechanics, Eq. 3, 7)
enum Energy { kElectrical, kJoule, kBackEmf, kMotorMech, kViscous, kCoulomb, kEnergyCount };

constexpr int kStateSize = 9 + kEnergyCount;
using State = Eigen::Matrix<double, kStateSize, 1>;
// Layout: [0,3) pose X_C, [3,6) velocity Xdot_C, [6,9) wheel angles, then the energies.

struct Electrical {
    Vec3 voltage; // V
    Vec3 current; // A
};

class Dynamics
{
  public:
    explicit Dynamics(const Params &p);

    // d/dt of the state for normalised inputs u (|u| already limited); fills `el` if given.
    State derivative(const State &s, const Vec3 &u, Electrical *el = nullptr) const;

    // One RK4 step of length h with u held (zero-order hold, as the PWM does).
    State rk4(const State &s, const Vec3 &u, double h) const;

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

    Params p_;
    Mat3 m_g_;
    Eigen::RowVector3d k_g_torque_; // third row of K_G: constant, set by l, r0 and alpha
    double sin_alpha_, cos_alpha_;
};

State initial_state(const Params &p);

} // namespace plant

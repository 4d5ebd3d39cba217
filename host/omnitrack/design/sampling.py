"""Can the control period follow the design? The error system of Eq. (21) with U_H, sampled.

The firmware realises U = M~1(Xdd_d + K_D e_dot + K_P e) + M~2 Xdot + M~1 K_H chi. On the
nominal model (M~1 Xdd + M~2 Xdot = U) that is Xdd = Xdd_d + K chi with K = [K_P K_D] + K_H,
so the error chi = [e; e_dot] is a double integrator under the feedback u = K chi:

    chi' = A0 chi + B1 u,   A0 = [[0, I], [0, 0]],   B1 = [0; -I],   A0 + B1 K = A - B1 R^-1 B1^T P

whose poles are the design's closed-loop poles. The firmware computes u from the sample at
t_k and holds it for one control period T (a zero-order hold). The loop analysed here also puts
the command one period late (u_k = K chi_{k-1}), the worst latency a port can have and still
keep its period: chi_{k+1} = Ad chi_k + Bd u_k, u_{k+1} = K chi_k, with Ad, Bd the zero-order
hold discretisation of (A0, B1). Its spectral radius must be below 1, and each continuous pole p
should reappear near e^{pT}.

Measured on the paper robot with R scaled (gains/paper_robot.toml; `omnitrack gains build
--report` gives p, |p|T, rho and the decay ratios; test/host/test_gains_sampling.py recomputes
rho independently): fastest pole p, |p|T at T = 1 ms, spectral radius rho of the delayed
sampled loop, the slowest decay of a sampled mode relative to its continuous pole
(ln|z| / (Re(p) T), 1 = as designed), the least damping of a sampled mode, and the gain margin
(the factor on K at which rho reaches 1):

    R scale  p (1/s)         |p|T    rho     decay  damping  margin  verdict
    1        -1.234+1.662j   0.0021  0.9989  1.00   0.60     405     ok (the paper's; 0.60 designed)
    1e-5     -256.4          0.256   0.9989  1.00   0.97     3.9     ok (paper_robot_strong.toml)
    3e-6     -467.7          0.468   0.9989  1.00   0.59     2.1     ok
    2e-6     -572.7          0.573   0.9989  0.64   0.44     1.7     warned
    1e-6     -809.7          0.810   0.9989  0.24   0.21     1.2     warned
    6.6e-7   -996.5          0.997   0.9991  0.09   0.09     1.0     warned
    6.5e-7   -1004           1.004   1.0029  -      -        -       refused
    1e-7     -2559           2.56    1.60    -      -        -       refused
    1e-8     -8092           8.09    2.85    -      -        -       refused

Every strong design has real continuous poles (damping 1). The delayed loop loses stability at
|p|T = 0.998, as an isolated first-order mode of rate |p| does at exactly 1: its sampled poles
solve z^2 - z + |p|T = 0, so |z| = sqrt(|p|T) once |p|T > 1/4; the gain margin is 1/(|p|T)
(1.995 at |p|T = 0.5). The lock-step bench, which applies the command from sample k during
period k and takes the velocity as the mean over the last period, is less demanding: discretised
the same way (state [chi_k; e_{k-1}]) it loses stability at |p|T = 2.0 (rho 1.13 at R / 10^7,
2.01 at R / 10^8), which a time-stepped simulation of that loop reproduces.

The rule, from those figures:
- refused: rho >= 1, or |p|T > PT_REFUSE = 1 (beyond it a fast mode cannot decay at all under a
  period's latency, whatever its coupling; the rho test agrees within 0.2 %);
- warned: stable, but |p|T > PT_WARN = 0.5, where the gain margin falls below 2 (a plant that
  accelerates twice as much per unit command as the nominal model, the kind of mismatch U_H is
  there for, would diverge) and the damping of the sampled fast mode is down to 0.54 from 1; or
  a sampled mode decays at less than DECAY_WARN = 1/2 of its designed rate (on the R family
  only from |p|T = 0.63, so |p|T decides there);
- silent below: both shipped designs (|p|T = 0.0021 and 0.256), whose sampled modes decay at
  least as fast as designed.
"""

import dataclasses

import numpy as np
import scipy  # its submodules load on first use: the CLI starts without them

from omnitrack.errors import InputError

PT_WARN = 0.5
PT_REFUSE = 1.0
DECAY_WARN = 0.5
MODEL = "zero-order hold at the control period, the command applied one period after its sample"


@dataclasses.dataclass
class SampledLoop:
    period_s: float
    continuous_poles: np.ndarray  # of A - B1 R^-1 B1^T P, sorted by real then imaginary part
    fastest_pole: complex
    pole_times_period: float  # |p| T of the fastest pole
    sampled_poles: np.ndarray  # of the delayed sampled loop (9: 6 of chi, 3 of the delay)
    spectral_radius: float
    matched: np.ndarray  # the sampled pole nearest e^{pT} for each continuous pole, in order
    decay_ratio: np.ndarray  # ln|z| / (Re(p) T) for each continuous pole: 1 = as designed
    refusal: str | None
    warning: str | None


def feedback(robot, design):
    """(A0, B1, K): the error double integrator and the acceleration feedback u = K chi."""
    z, i = np.zeros((3, 3)), np.eye(3)
    a0 = np.block([[z, i], [z, z]])
    k = np.hstack([np.diag(robot.kp), np.diag(robot.kd)]) + design.K_H
    return a0, design.B1, k


def delayed_loop(a0, b1, k, period_s):
    """The delayed sampled loop's matrix, on the state [chi_k; u_k], u_k the command held
    during period k, computed from chi_{k-1}."""
    n, m = b1.shape
    ad, bd, *_ = scipy.signal.cont2discrete(
        (a0, b1, np.eye(n), np.zeros((n, m))), period_s, method="zoh"
    )
    return np.block([[ad, bd], [k, np.zeros((m, m))]])


def pole_text(p: complex) -> str:
    """A pole in 1/s, the upper one of a complex pair."""
    return f"{p.real:.4g}{abs(p.imag):+.4g}j 1/s" if p.imag else f"{p.real:.4g} 1/s"


def _ms(period_s):
    return f"{period_s * 1e3:g} ms"


def _rate(period_s):
    hz = 1 / period_s
    return f"{hz / 1e3:g} kHz" if hz >= 1e3 else f"{hz:g} Hz"


def analyse(robot, design) -> SampledLoop:
    """The sampled loop of a design, and the rule's verdict on it (a refusal or a warning)."""
    T = robot.control_period_s
    a0, b1, k = feedback(robot, design)
    if not (np.isfinite(k).all() and np.isfinite(b1).all()):
        # the robot's ranges keep this from happening; eigvals would raise on it
        raise InputError(f"{robot.path}: controller: the design's gains are not finite numbers")
    poles = np.linalg.eigvals(a0 + b1 @ k)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    fastest = complex(poles[np.argmax(np.abs(poles))])
    pt = abs(fastest) * T
    z = np.linalg.eigvals(delayed_loop(a0, b1, k, T))
    rho = float(np.abs(z).max())
    # Each continuous pole is paired with one sampled pole, the pairing that minimises the total
    # distance to e^{pT}; the delay's poles are the ones left over.
    target = np.exp(poles * T)
    _, col = scipy.optimize.linear_sum_assignment(np.abs(target[:, None] - z[None, :]))
    matched = z[col]
    with np.errstate(divide="ignore"):
        decay = np.log(np.abs(matched)) / (poles.real * T)
    where = f"{robot.path}: controller"
    fast = pole_text(fastest)
    refusal = warning = None
    if rho >= 1 or pt > PT_REFUSE:
        if rho >= 1:
            why = f"at {_rate(T)} the sampled loop is unstable (spectral radius {rho:.4g})"
        else:
            why = (
                f"at {_rate(T)} the sampled loop is stable (spectral radius {rho:.4g}) but "
                "cannot follow a pole that fast"
            )
        refusal = (
            f"{where}: the design's fastest closed-loop pole, {fast}, needs |p|T <= "
            f"{PT_REFUSE:g} at T = {_ms(T)} (it has {pt:.3g}) with the command one period late: "
            f"{why}; raise R or the control rate"
        )
    elif pt > PT_WARN or decay.min() < DECAY_WARN:
        w = int(np.argmin(decay))
        s = np.log(complex(matched[w])) / T
        margin = f", above {PT_WARN:g}: a gain margin below 2" if pt > PT_WARN else ""
        warning = (
            f"{where}: the design's fastest closed-loop pole, {fast}, has |p|T = {pt:.3g} at "
            f"T = {_ms(T)}{margin}; the sampled loop is "
            f"stable (spectral radius {rho:.4g}), but with the command one period late its pole "
            f"for {pole_text(complex(poles[w]))} decays at {decay[w]:.0%} of the designed rate "
            f"(|z| = {abs(matched[w]):.3g} against e^(pT) = {abs(target[w]):.3g}, damping "
            f"{-s.real / abs(s):.2f} against {-poles[w].real / abs(poles[w]):.2f}); "
            "raise R or the control rate"
        )
    return SampledLoop(T, poles, fastest, pt, z, rho, matched, decay, refusal, warning)


def report(s: SampledLoop) -> dict:
    """The sampled loop's part of the JSON report."""
    pair = lambda v: [float(v.real), float(v.imag)]  # noqa: E731
    return {
        "model": MODEL,
        "control_period_s": s.period_s,
        "continuous_poles": [pair(p) for p in s.continuous_poles],
        "fastest_pole": pair(s.fastest_pole),
        "fastest_pole_times_period": s.pole_times_period,
        "sampled_poles": [
            pair(z)
            for z in s.sampled_poles[np.lexsort((s.sampled_poles.imag, s.sampled_poles.real))]
        ],
        "sampled_spectral_radius": s.spectral_radius,
        "matched_sampled_poles": [pair(z) for z in s.matched],
        "exp_pole_times_period": [pair(np.exp(p * s.period_s)) for p in s.continuous_poles],
        "decay_ratio": [float(r) if np.isfinite(r) else None for r in s.decay_ratio],
        "limits": {
            "warn_pole_times_period": PT_WARN,
            "refuse_pole_times_period": PT_REFUSE,
            "warn_decay_ratio": DECAY_WARN,
        },
        "warning": s.warning,
    }

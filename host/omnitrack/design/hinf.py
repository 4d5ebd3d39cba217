"""A textbook H-infinity state feedback for the error system of Eq. (21), beside the paper's design.

The error system in the stable sign convention (docs/paper-errata.md, erratum 1), with the
lumped uncertainty delta as the disturbance and the compensation u = M~1^-1 U_H as the control,
both entering through B1, and the performance output of the paper's cost, Eq. (26):

    chi' = A chi + B1 delta + B1 u,   z = [Q^1/2 chi; R^1/2 u],   u = K chi.

gamma* is the infimum over stabilising K of the H-infinity norm from delta to z. It is found
twice, and the two must agree within GAMMA_AGREEMENT:
- gamma-iteration with SLICOT's H-infinity synthesis (slycot.sb10fd, the routine family of
  python-control's hinfsyn): a gamma is achieved when the central controller exists and its
  closed loop, measured with python-control's linfnorm, is stable with a norm below gamma. The
  measurement is y = chi + EPS_MEASUREMENT n, since SLICOT needs D21 of full row rank (from
  1e-2 down to 1e-4 gamma* does not move; below 1e-5 sb10fd fails). The norm is the
  certificate: sb10fd alone returns a controller down to gamma = 0.551, from an ill-conditioned
  X-Riccati equation. hinfsyn itself is not used: it searches from gamma = 1e100 and stops at
  the lowest gamma whose central closed loop is stable, here 0.537 with a closed loop of norm
  1.83.
- bisection on the state-feedback Riccati equation
  A^T X + X A + X B1 (gamma^-2 I - R^-1) B1^T X + Q = 0, whose term in B1 is indefinite:
  a gamma is achieved when the Hamiltonian has no imaginary eigenvalue and its stable subspace
  gives X = X^T >= 0.
The gain K = -R^-1 B1^T X is computed at gamma = gamma* (1 + GAMMA_MARGIN) rounded up to
GAMMA_DIGITS significant digits, where X is finite and well conditioned; the round value keeps
the header independent of the last bits of either search.
"""

import math
import warnings

import control
import numpy as np
import scipy  # its submodules load on first use: the CLI starts without them
import slycot

from omnitrack.design import riccati_refine
from omnitrack.design.error_system import RESIDUAL_LIMIT, Check, Design, error_dynamics
from omnitrack.errors import InputError

GAMMA_MARGIN = 1e-3
GAMMA_DIGITS = 4
GAMMA_AGREEMENT = 1e-6  # relative; each search below stops at a bracket narrower than this
RICCATI_RTOL = 1e-10
SLYCOT_RTOL = 1e-8
EPS_MEASUREMENT = 1e-3
NORM_TOL = 1e-10


def performance_output(robot):
    """(C1, D12) of z = C1 chi + D12 u = [Q^1/2 chi; R^1/2 u]."""
    q_half = np.real(scipy.linalg.sqrtm(robot.Q))
    r_half = np.real(scipy.linalg.sqrtm(robot.R))
    c1 = np.vstack([q_half, np.zeros((3, 6))])
    d12 = np.vstack([np.zeros((6, 3)), r_half])
    return c1, d12


def closed_loop(robot, K):
    """The closed loop from delta to z under u = K chi, a python-control state space."""
    A, B1 = error_dynamics(robot)
    c1, d12 = performance_output(robot)
    return control.ss(A + B1 @ K, B1, c1 + d12 @ K, np.zeros((9, 3)))


def hinf_norm(robot, K) -> tuple[float, float]:
    """(H-infinity norm from delta to z, the frequency in rad/s where it peaks); inf if the
    closed loop is not stable."""
    sys = closed_loop(robot, K)
    if np.linalg.eigvals(sys.A).real.max() >= 0:
        return math.inf, math.nan
    peak, omega = control.linfnorm(sys, tol=NORM_TOL)
    return float(peak), float(omega)


def riccati_solution(robot, gamma):
    """The stabilising X >= 0 of the state-feedback H-infinity Riccati equation at gamma, from
    the Hamiltonian's stable subspace; None if gamma is not achieved."""
    A, B1 = error_dynamics(robot)
    c1, _ = performance_output(robot)
    s = B1 @ (np.eye(3) / gamma**2 - np.linalg.inv(robot.R)) @ B1.T
    h = np.block([[A, s], [-c1.T @ c1, -A.T]])
    w, v = np.linalg.eig(h)
    scale = np.abs(w).max()
    if np.abs(w.real).min() <= 1e-10 * scale:
        return None  # an imaginary eigenvalue: the norm gamma is reached at that frequency
    stable = v[:, w.real < 0]
    x1, x2 = stable[:6], stable[6:]
    if stable.shape[1] != 6 or np.linalg.cond(x1) > 1e12:
        return None
    x = np.real(x2 @ np.linalg.inv(x1))
    x = (x + x.T) / 2
    return x if np.linalg.eigvalsh(x).min() >= 0 else None


def upper_bound(robot) -> float:
    """A gamma every search starts from: above the norm of the open loop (K = 0), which the
    stable A of erratum 1 achieves."""
    return 1.01 * hinf_norm(robot, np.zeros((3, 6)))[0]


def _bisect(achieved, upper, rtol):
    lo, hi = 0.0, upper
    if not achieved(hi):
        return None
    while hi - lo > rtol * hi:
        mid = (lo + hi) / 2
        if achieved(mid):
            hi = mid
        else:
            lo = mid
    return hi


def gamma_star_riccati(robot, rtol=RICCATI_RTOL):
    """gamma* by bisection on the Riccati equation: the smallest gamma found achieved."""
    return _bisect(lambda g: riccati_solution(robot, g) is not None, upper_bound(robot), rtol)


def measured_plant(robot, eps=EPS_MEASUREMENT):
    """The generalised plant for SLICOT: inputs [delta; n; u], outputs [z; y], y = chi + eps n."""
    A, B1 = error_dynamics(robot)
    c1, d12 = performance_output(robot)
    b = np.hstack([B1, np.zeros((6, 6)), B1])
    c = np.vstack([c1, np.eye(6)])
    d = np.block(
        [
            [np.zeros((9, 3)), np.zeros((9, 6)), d12],
            [np.zeros((6, 3)), eps * np.eye(6), np.zeros((6, 3))],
        ]
    )
    return control.ss(A, b, c, d)


def slycot_achieves(plant, gamma) -> bool:
    """Whether SLICOT's central controller at gamma exists and its closed loop has norm < gamma."""
    n, m, p = plant.nstates, plant.ninputs, plant.noutputs
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ak, bk, ck, dk, _ = slycot.sb10fd(
                n, m, p, 3, 6, gamma, plant.A, plant.B, plant.C, plant.D
            )
    except slycot.exceptions.SlycotError:
        return False
    loop = plant.lft(control.ss(ak, bk, ck, dk))
    if np.linalg.eigvals(loop.A).real.max() >= 0:
        return False
    return float(control.linfnorm(loop, tol=NORM_TOL)[0]) < gamma


def gamma_star_slycot(robot, rtol=SLYCOT_RTOL, eps=EPS_MEASUREMENT):
    """gamma* by gamma-iteration on SLICOT's synthesis: the smallest gamma found achieved."""
    plant = measured_plant(robot, eps)
    return _bisect(lambda g: slycot_achieves(plant, g), upper_bound(robot), rtol)


def design_gamma(gamma_star: float) -> float:
    """gamma* (1 + GAMMA_MARGIN), rounded up to GAMMA_DIGITS significant digits."""
    g = gamma_star * (1 + GAMMA_MARGIN)
    step = 10.0 ** (math.floor(math.log10(g)) - GAMMA_DIGITS + 1)
    return round(math.ceil(g / step) * step, 12)


def riccati_residual(robot, gamma, X) -> float:
    """Frobenius norm of the Riccati equation's left side over the sum of its terms' norms."""
    A, B1 = error_dynamics(robot)
    c1, _ = performance_output(robot)
    g = np.eye(3) / gamma**2 - np.linalg.inv(robot.R)
    terms = [X @ A, A.T @ X, X @ B1 @ g @ B1.T @ X, c1.T @ c1]
    return float(np.linalg.norm(sum(terms)) / sum(np.linalg.norm(t) for t in terms))


def synthesise(robot) -> Design:
    """gamma*, the gain at the design gamma, and every check; raises InputError if one fails."""
    where = f"{robot.path}: controller"
    star_riccati = gamma_star_riccati(robot)
    star_slycot = gamma_star_slycot(robot)
    for method, star in (("Riccati bisection", star_riccati), ("slycot", star_slycot)):
        if star is None:
            raise InputError(
                f"{where}: the H-infinity design failed: {method} reaches no gamma up to "
                f"{upper_bound(robot):.6g}, above the norm without U_H"
            )
    gamma_star = max(star_riccati, star_slycot)
    gamma = design_gamma(gamma_star)
    A, B1 = error_dynamics(robot)
    r_inv = np.linalg.inv(robot.R)
    # scipy's solver takes the indefinite term as the inverse of an input weight
    weight = np.linalg.inv(r_inv - np.eye(3) / gamma**2)
    c1, _ = performance_output(robot)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            X = scipy.linalg.solve_continuous_are(A, B1, c1.T @ c1, weight)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(
            f"{where}: the H-infinity Riccati equation has no solution ({exc})"
        ) from None
    exact = riccati_refine.refine(robot, "hinf", gamma, X, where)
    X = riccati_refine.to_array(exact)
    K_exact = riccati_refine.gain(robot, exact)
    K = riccati_refine.to_array(K_exact)
    eig_cl = np.linalg.eigvals(A + B1 @ K)
    eig_x = np.linalg.eigvalsh((X + X.T) / 2)
    residual = riccati_residual(robot, gamma, X)
    asym = float(np.abs(X - X.T).max() / np.abs(X).max())
    norm, omega = hinf_norm(robot, K)
    spread = abs(star_riccati - star_slycot) / gamma_star
    checks = [
        Check(
            f"gamma* of Riccati bisection and slycot gamma-iteration agree within "
            f"{GAMMA_AGREEMENT:g}",
            spread <= GAMMA_AGREEMENT,
            f"{star_riccati:.9g} and {star_slycot:.9g}, relative difference {spread:.1e}",
        ),
        Check(
            "X = X^T > 0",
            asym < 1e-12 and eig_x.min() > 0,
            f"asymmetry {asym:.1e}, min eigenvalue {eig_x.min():.6g}",
        ),
        Check(
            "relative residual of the H-infinity Riccati equation <= 1e-9",
            residual <= RESIDUAL_LIMIT,
            f"{residual:.3e}",
        ),
        Check(
            "A + B1 K is Hurwitz",
            eig_cl.real.max() < 0,
            f"max real part {eig_cl.real.max():.6g}",
        ),
        Check(
            "H-infinity norm from delta to z <= gamma",
            norm <= gamma,
            f"{norm:.9g} at {omega:.4g} rad/s, gamma = {gamma:g}",
        ),
    ]
    design = Design(
        A,
        B1,
        X,
        K,
        eig_cl,
        residual,
        checks,
        kind="hinf",
        gamma=gamma,
        gamma_star=gamma_star,
        K_H_exact=K_exact,
    )
    failed = [c for c in checks if not c.passed]
    if failed:
        raise InputError(f"{where}: design check failed: {failed[0].name} ({failed[0].detail})")
    return design

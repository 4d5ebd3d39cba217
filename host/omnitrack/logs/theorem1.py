"""Theorem 1 on a bench run (docs/theorem1.md): delta(t) of Eq. (16) rebuilt from the true plant
state and the nominal model, and both sides of the dissipation inequality over [0, T]:

    lhs = chi(T)^T P chi(T) + int chi^T Q chi dt
        <= rhs = chi(0)^T P chi(0) + gamma^-2 int |delta|^2 dt

chi = [e; e_dot] of the TRUE pose against the firmware's X_d; P, Q and gamma are those of the
design the firmware ran. Steps are held in blocks and scored with numpy a block at a time: the
per-step cost is two appends of the encoded messages, and the memory stays bounded.
"""

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from omnitrack import atomic_files, builddir, project
from omnitrack.design import model
from omnitrack.design.control import wrap_angles
from omnitrack.errors import InputError
from omnitrack.messages import lcmtypes

BLOCK = 4096  # steps scored at a time
# A step's row: seq, then x_d, v_d (telemetry), x, v (plant), duty, u (telemetry).
_XD, _VD, _X, _V, _DUTY, _U = 1, 4, 7, 10, 13, 16
WIDTH = 19
KEYS = (
    "lhs",
    "rhs",
    "holds",
    "applies",
    "design",
    "gamma",
    "v0",
    "vT",
    "int_chi_q",
    "int_chi_sq",
    "int_delta_sq",
    "max_delta",
    "int_saturation_sq",
    "why",
)


def _design_key(design) -> str:
    """The hash of a design's values (not its file's name) and of the code that synthesises it."""
    h = hashlib.sha256()
    for f in dataclasses.fields(design):
        if f.name in ("path", "sha256"):
            continue
        value = getattr(design, f.name)
        if isinstance(value, np.ndarray):
            value = [float(v).hex() for v in value.ravel().tolist()] + list(value.shape)
        elif isinstance(value, float):
            value = value.hex()
        h.update(json.dumps([f.name, value]).encode())
    for source in sorted(Path(model.__file__).parent.glob("*.py")):
        h.update(source.name.encode() + source.read_bytes())
    return h.hexdigest()


def riccati_p(design) -> list:
    """Eq. (23)'s P of the design, as lists: from the build's cache where these values were
    synthesised by this code before, else synthesised (half a second, most of it importing scipy
    and refining P in extended precision, the same bits on every machine) and cached. A cache
    entry that cannot be read, or is no 6x6 of finite numbers, is synthesised again. An
    installed wheel caches only in a build directory given ($OMNITRACK_BUILD_DIR)."""
    path = builddir.path("cache", "theorem1", _design_key(design) + ".json")
    try:
        rows = json.loads(path.read_text())["P"]
        P = [[float.fromhex(v) for v in row] for row in rows]
        if len(P) == 6 and all(len(r) == 6 and all(map(math.isfinite, r)) for r in P):
            return P
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    from omnitrack.design.synthesis import synthesise  # scipy loads only for a design not cached

    P = synthesise(design).P.tolist()
    if project.installed() and builddir.ENV_VAR not in os.environ:
        return P  # a wheel's build directory is inside the installed package: never written
    try:
        atomic_files.make_dir(path.parent)
        atomic_files.write_json_atomic(path, {"P": [[v.hex() for v in row] for row in P]})
    except (OSError, InputError):
        pass  # a build directory that cannot be written: synthesised every time
    return P


def not_evaluated(why: str, design: str | None = None) -> dict:
    """theorem1 of a run it cannot be evaluated on: every key, the numbers None."""
    out: dict = dict.fromkeys(KEYS)
    out.update(applies=False, design=design, why=why)
    return out


def _mat3(m, c0, c1, c2):
    """m @ [c0; c1; c2] on columns, in a fixed order: the bits never depend on how a linear
    algebra library would split the product."""
    return [m[i][0] * c0 + m[i][1] * c1 + m[i][2] * c2 for i in range(3)]


def quadratic(m, cols):
    """x^T m x for each row x of the columns `cols`."""
    out = np.zeros_like(cols[0])
    for i, ci in enumerate(cols):
        for j, cj in enumerate(cols):
            if m[i][j] != 0.0:
                out += m[i][j] * ci * cj
    return out


class NominalModel:
    """The nominal model's acceleration M~1(theta)^-1 (U - M~2(theta, thetadot) Xdot) for many
    states at once, by the exact split of erratum 12: M~1(theta) = M1 Rz(-theta) and
    M~2 Xdot = M2V Rz(-theta) Xdot + M2W thetadot^2."""

    def __init__(self, robot):
        split = model.nominal_split(robot)
        self.m1_inv = np.linalg.inv(split["M1"]).tolist()
        self.m2v = split["M2V"].tolist()
        self.m2w = split["M2W"].tolist()

    def acceleration(self, x, v, u):
        """x, v, u: (n, 3) arrays; Xdd of the nominal model, (n, 3)."""
        c, s = np.cos(x[:, 2]), np.sin(x[:, 2])
        w = v[:, 2]
        body = (c * v[:, 0] + s * v[:, 1], c * v[:, 1] - s * v[:, 0], w)  # Rz(-theta) Xdot
        m2 = _mat3(self.m2v, *body)
        w2 = w * w
        q = _mat3(self.m1_inv, *(u[:, i] - m2[i] - self.m2w[i] * w2 for i in range(3)))
        return np.stack([c * q[0] - s * q[1], s * q[0] + c * q[1], q[2]], axis=1)

    def input_acceleration_sq(self, du):
        """|M~1(theta)^-1 du|^2 per row: Rz(theta) keeps the norm, so theta is not needed."""
        q = _mat3(self.m1_inv, du[:, 0], du[:, 1], du[:, 2])
        return q[0] * q[0] + q[1] * q[1] + q[2] * q[2]


def chi_of(x_d, v_d, x, v):
    """chi = [e; e_dot], (n, 6): e = X_d - X with theta wrapped to [-pi, pi)."""
    e = x_d - x
    e[:, 2] = wrap_angles(e[:, 2])
    return np.concatenate([e, v_d - v], axis=1)


def delta_of(nominal: NominalModel, x, v, x_next, v_next, duty, period):
    """delta of Eq. (16) over each control period, (n, 3): the true mean acceleration (the
    forward difference of the true velocity) less the nominal model's under the command the
    plant received (the duty, held over the period), evaluated at the period's midpoint."""
    mid_x, mid_v = (x + x_next) / 2, (v + v_next) / 2
    return (v_next - v) / period - nominal.acceleration(mid_x, mid_v, duty)


def squares(a):
    """|row|^2 for each row of a."""
    out = a[:, 0] * a[:, 0]
    for i in range(1, a.shape[1]):
        out += a[:, i] * a[:, i]
    return out


def energy(P, chi_row) -> float:
    """chi^T P chi of one chi."""
    return float(quadratic(P, [np.array([c]) for c in chi_row])[0])


def evaluate(P, Q, gamma, chi, delta, period, chi_end=None) -> dict:
    """Both sides from sampled chi (n, 6) and delta (n, 3), by left Riemann sums at `period`;
    chi(T) is `chi_end`, else chi's last sample."""
    end = chi[-1] if chi_end is None else chi_end
    v0, vt = energy(P.tolist(), chi[0]), energy(P.tolist(), end)
    int_q = float(np.sum(quadratic(Q.tolist(), [chi[:, i] for i in range(6)]))) * period
    int_d = float(np.sum(squares(delta))) * period
    return {"lhs": vt + int_q, "rhs": v0 + int_d / gamma**2, "v0": v0, "vT": vt}


class Theorem1:
    """Collects the steps of one run (add, once per step in seq order) and scores them
    (result, once)."""

    def __init__(self, design, period: float, controller: str, types):
        self.design = design
        self.period = period
        self.applies = controller == "robust"  # Theorem 1 is about the law with U_H (Eq. 22)
        self.P = riccati_p(design)
        self.Q = design.Q.tolist()
        self.nominal = NominalModel(design)
        self.tel_dtype = lcmtypes.record_dtype(types.telemetry_t)
        self.plant_dtype = lcmtypes.record_dtype(types.plant_state_t)
        self.tel: list[bytes] = []  # the encoded messages of the steps not yet scored
        self.plant: list[bytes] = []
        self.held: np.ndarray | None = None  # the last row, scored once its successor is known
        self.first_seq: int | None = None
        self.chi0: np.ndarray | None = None
        self.chi_end: np.ndarray | None = None
        self.sums: dict[str, list] = {k: [] for k in ("chi_q", "chi_sq", "delta_sq", "sat")}
        self.max_delta_sq = 0.0
        self.gaps = 0  # steps whose successor is missing: no forward difference
        self.unsampled = 0  # steps without a finite X_d, Xdot_d, pose or duty
        self.seen = 0  # steps scored or refused
        self.u_unsampled = 0  # steps without u (the CAN link's fast telemetry)

    def add(self, step) -> None:
        self.tel.append(step.telemetry_data)
        self.plant.append(step.plant_data)
        if len(self.tel) >= BLOCK:
            self._flush()

    def add_records(self, tel, plant) -> None:
        """Many steps at once: their telemetry_t and plant_state_t records, in seq order."""
        self._flush()
        for lo in range(0, len(tel), BLOCK):
            self._take(tel[lo : lo + BLOCK], plant[lo : lo + BLOCK])

    def _records(self, encoded, dtype):
        data = b"".join(encoded)
        if len(data) != len(encoded) * dtype.itemsize:  # bytes past a message's end
            data = b"".join(d[: dtype.itemsize] for d in encoded)
        return np.frombuffer(data, dtype=dtype)

    def _flush(self) -> None:
        tel = self._records(self.tel, self.tel_dtype)
        plant = self._records(self.plant, self.plant_dtype)
        self.tel, self.plant = [], []
        self._take(tel, plant)

    def _take(self, tel, plant) -> None:
        block = np.concatenate(
            [
                tel["seq"].astype(np.float64)[:, None],
                *(tel[f].astype(np.float64) for f in ("x_d", "v_d")),
                *(plant[f].astype(np.float64) for f in ("x", "v")),
                *(tel[f].astype(np.float64) for f in ("duty", "u")),
            ],
            axis=1,
        )
        if self.held is not None:
            block = np.vstack([self.held, block])
        if len(block) == 0:
            return
        if self.first_seq is None:
            self.first_seq = int(block[0, 0])
        if len(block) > 1:
            nxt = block[1:]
            self._score(block[:-1], nxt[:, 0], nxt[:, _X : _X + 3], nxt[:, _V : _V + 3])
        self.held = block[-1:].copy()

    def _score(self, rows, next_seq, next_x, next_v) -> None:
        n = len(rows)
        self.seen += n
        ok = np.isfinite(rows[:, 1:_U]).all(axis=1) & np.isfinite(next_x).all(axis=1)
        ok &= np.isfinite(next_v).all(axis=1)
        consecutive = next_seq == rows[:, 0] + 1
        self.unsampled += int(n - ok.sum())
        self.gaps += int(n - consecutive.sum())
        if self.unsampled or self.gaps:
            return  # the run cannot be scored: result() says why
        x, v, duty = rows[:, _X : _X + 3], rows[:, _V : _V + 3], rows[:, _DUTY : _DUTY + 3]
        chi = chi_of(rows[:, _XD : _XD + 3], rows[:, _VD : _VD + 3], x, v)
        if self.chi0 is None:
            self.chi0 = chi[0]
        self.chi_end = chi[-1]
        delta = delta_of(self.nominal, x, v, next_x, next_v, duty, self.period)
        delta_sq = squares(delta)
        self.sums["chi_q"].append(float(np.sum(quadratic(self.Q, [chi[:, i] for i in range(6)]))))
        self.sums["chi_sq"].append(float(np.sum(squares(chi))))
        self.sums["delta_sq"].append(float(np.sum(delta_sq)))
        self.max_delta_sq = max(self.max_delta_sq, float(delta_sq.max()))
        u = rows[:, _U : _U + 3]
        if np.isfinite(u).all():
            self.sums["sat"].append(float(np.sum(self.nominal.input_acceleration_sq(duty - u))))
        else:
            self.u_unsampled += n

    def result(self, final_plant) -> dict:
        """theorem1 of metrics.json; `final_plant` is the plant state after the last step."""
        name = self.design.name
        self._flush()
        if self.held is None:
            return not_evaluated("no steps", name)
        if final_plant is None:
            return not_evaluated("no plant state after the last step", name)
        self._score(
            self.held,
            np.array([float(final_plant.seq)]),
            np.array([final_plant.x], dtype=np.float64),
            np.array([final_plant.v], dtype=np.float64),
        )
        if self.unsampled:
            return not_evaluated(
                f"no finite X_d, Xdot_d, pose or duty on {self.unsampled} of {self.seen} steps",
                name,
            )
        if self.gaps:
            return not_evaluated(
                f"steps are missing: {self.gaps} of {self.seen} steps have no successor", name
            )
        if self.first_seq != 0:
            return not_evaluated("step 0 is missing: chi(0) is unknown", name)
        h, gamma = self.period, self.design.gamma
        v0, vt = energy(self.P, self.chi0), energy(self.P, self.chi_end)
        total = {k: math.fsum(v) * h for k, v in self.sums.items()}
        lhs = vt + total["chi_q"]
        rhs = v0 + total["delta_sq"] / gamma**2
        return {
            "lhs": lhs,
            "rhs": rhs,
            "holds": bool(lhs <= rhs),
            "applies": self.applies,
            "design": name,
            "gamma": gamma,
            "v0": v0,
            "vT": vt,
            "int_chi_q": total["chi_q"],
            "int_chi_sq": total["chi_sq"],
            "int_delta_sq": total["delta_sq"],
            "max_delta": math.sqrt(self.max_delta_sq),
            "int_saturation_sq": None if self.u_unsampled else total["sat"],
            "why": None if self.applies else "the non-robust law has no U_H of Eq. (22)",
        }

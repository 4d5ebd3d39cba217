"""`omnitrack gains build|check`: robot file -> verified design -> fixed-point C header."""

import json
import sys

import numpy as np

from omnitrack.atomic_files import atomic_outputs
from omnitrack.design import gains, header, sampling
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError, RunError


def add_parser(subparsers):
    parser = subparsers.add_parser(
        "gains", help="compute the controller gains and emit the C header"
    )
    sub = parser.add_subparsers(dest="gains_command", required=True)
    build = sub.add_parser("build", help="solve Eq. (23), verify, quantise and write the header")
    build.add_argument("robot", help="robot description file (TOML)")
    build.add_argument("-o", "--output", required=True, help="C header to write")
    build.add_argument("--report", help="JSON report to write")
    build.add_argument("--quiet", action="store_true", help="print nothing on success")
    build.set_defaults(func=run_build)
    check = sub.add_parser("check", help="say whether a header matches its robot file")
    check.add_argument("robot")
    check.add_argument("header")
    check.set_defaults(func=run_check)


def _warn(gs):
    """A design the control period follows only loosely is written, with one line on stderr."""
    if gs.sampled.warning:
        print(f"warning: {gs.sampled.warning}", file=sys.stderr)


def run_build(args):
    gs = gains.build(load_robot(args.robot))
    _warn(gs)
    text = header.generate(gs)
    targets = [args.output] + ([args.report] if args.report else [])
    with atomic_outputs(targets) as temps:
        with open(temps[0], "w") as f:
            f.write(text)
        if args.report:
            with open(temps[1], "w") as f:
                json.dump(gains.report(gs), f, indent=1)
                f.write("\n")
    if not args.quiet:
        print_summary(gs, sys.stdout)
        print(f"wrote {args.output}" + (f" and {args.report}" if args.report else ""))
    return 0


def run_check(args):
    gs = gains.build(load_robot(args.robot))
    _warn(gs)
    expected = header.generate(gs)
    try:
        with open(args.header) as f:
            actual = f.read()
    except OSError as exc:
        raise InputError(f"{args.header}: cannot read: {exc.strerror}") from None
    if actual == expected:
        print(f"{args.header}: matches {args.robot}")
        return 0
    first = next(
        i
        for i, (a, b) in enumerate(zip(actual.splitlines() + [""], expected.splitlines() + [""]))
        if a != b
    )
    raise RunError(
        f"{args.header}: does not match {args.robot} (first difference at line {first + 1})"
    )


def _matrix(m, indent="    "):
    return "\n".join(indent + " ".join(f"{v:9.5f}" for v in row) for row in np.atleast_2d(m))


def print_summary(gs, out):
    d, r = gs.design, gs.robot
    w = out.write
    w(f"robot {r.name} ({r.path}, sha256 {r.sha256[:12]}...), design {d.kind}, ")
    w(f"gamma = {d.gamma:g}" + (f" (gamma* = {d.gamma_star:.9g})" if d.kind == "hinf" else ""))
    w("\n\n")
    w("checks:\n")
    for c in d.checks:
        w(f"  [{'ok' if c.passed else 'FAIL'}] {c.name}: {c.detail}\n")
    riccati = "X" if d.kind == "hinf" else "P"
    eig_p = " ".join(f"{v:.5f}" for v in np.linalg.eigvalsh(d.P))
    w(f"\neigenvalues of {riccati}:\n    {eig_p}\n")
    w(f"\nK_H = -R^-1 B1^T {riccati} (3x6):\n" + _matrix(d.K_H) + "\n")
    eig = sorted(d.closed_loop_eigenvalues, key=lambda z: (z.real, z.imag))
    w(f"\nclosed-loop poles of A - B1 R^-1 B1^T {riccati}:\n")
    w("    " + ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in eig) + "\n")
    norm, omega = gs.hinf_norm
    w(
        f"\nH-infinity norm of the closed loop from delta to z = [Q^1/2 chi; R^1/2 M~1^-1 U_H]: "
        f"{norm:.6g} (peak at {omega:.4g} rad/s)\n"
    )
    s = gs.sampled
    w(
        f"\nsampled at T = {s.period_s * 1e3:g} ms, command one period late: fastest pole "
        f"{sampling.pole_text(s.fastest_pole)}, |p|T = {s.pole_times_period:.3g} "
        f"(warned above {sampling.PT_WARN:g}, refused above {sampling.PT_REFUSE:g}), "
        f"spectral radius {s.spectral_radius:.5f}\n"
    )
    w(
        f"\nM~1(theta): exact split M~1(0) Rz(-theta); worst error over theta after quantisation "
        f"{gs.m1_split_error:.3e}\n"
    )
    w("\nquantisation:\n")
    w(f"    {'constant':<18} {'format':<8} {'max |value|':>12} ")
    w(f"{'max |error|':>12} {'headroom':>9}\n")
    for c in gs.constants:
        head = "-" if not np.isfinite(c.headroom_bits) else f"{c.headroom_bits:.2f} b"
        w(
            f"    {c.name:<18} {c.format:<8} {np.abs(c.value).max():12.6g} "
            f"{np.abs(c.error).max():12.3e} {head:>9}\n"
        )
    f = gs.feasibility
    w("\nfeasibility: peak |u| of the nominal feedforward (|u| <= 1 is the 12 V supply)\n")
    w(f"    rose, t0 = 150 s      {f['peak_abs_u']['rose_t0_150s']:.3f}\n")
    w(f"    astroid, t0 = 150 s   {f['peak_abs_u']['astroid_t0_150s']:.3f}\n")
    w(f"    circle, Eq. (31)      {f['peak_abs_u']['circle_eq31']:.3f}\n")
    t0 = {
        k: "none below 1e6 s" if v is None else f"{v:.1f} s" for k, v in f["shortest_t0_s"].items()
    }
    w(f"    shortest t0 for |u| <= {f['u_max_feasible']}: ")
    w(f"rose {t0['rose']}, astroid {t0['astroid']}\n")

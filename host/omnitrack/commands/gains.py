"""`omnitrack gains build|check`: robot file -> verified design -> fixed-point C header."""

import argparse
import json
import math
import sys

import numpy as np

from omnitrack import input_files
from omnitrack.atomic_files import atomic_outputs
from omnitrack.commands.options import count, positive, workers
from omnitrack.design import gains, header, sampling
from omnitrack.design.robot import load_robot
from omnitrack.errors import InputError, RunError
from omnitrack.messages import run_fields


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
    tn = sub.add_parser(
        "tune",
        help="search the design weights over an uncertainty box with SIL campaigns",
        description="Each candidate (R x scale, Q x scale, gamma as a fraction of its largest "
        "value, K_P and K_D x scale) is written as a robot file, checked as `gains build` does, "
        "and run by a SIL campaign of the robust controller over the box's draws and scenarios. "
        "The chosen design has the least p95 of the mean tracking error within the constraints.",
    )
    tn.add_argument("robot", help="the current design's robot file")
    tn.add_argument(
        "--uncertainty",
        required=True,
        metavar="BOX.toml",
        help="a campaign file: its scenarios, distributions, seed and link (e.g. "
        "hil/campaigns/tune-box.toml)",
    )
    tn.add_argument("--out", required=True, help="output directory")
    tn.add_argument("--r-scales", type=_numbers, default=[1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5])
    tn.add_argument("--q-scales", type=_numbers, default=[1.0])
    tn.add_argument(
        "--gamma-fracs",
        type=_numbers,
        default=[0.5],
        help="gamma over its largest value, in (0, 1)",
    )
    tn.add_argument("--kp-scales", type=_numbers, default=[1.0])
    tn.add_argument("--kd-scales", type=_numbers, default=[1.0])
    tn.add_argument("--draws", type=count, default=10, help="draws of the box per candidate")
    tn.add_argument(
        "--max-saturated",
        type=_fraction,
        default=0.5,
        help="largest p95 of the saturated fraction of steps (default 0.5)",
    )
    tn.add_argument(
        "--max-energy-per-m",
        type=positive,
        default=math.inf,
        metavar="J",
        help="largest mean electrical energy per metre of path driven (default: none)",
    )
    tn.add_argument(
        "--max-time-lag",
        type=_fraction,
        default=1.0,
        metavar="FRACTION",
        help="largest p95 of the path clock's lag, as a fraction of the run's time, that time "
        "scaling may cost (default 1: any)",
    )
    run_fields.add_arguments(tn, "the box's", run_fields.campaign_options())
    tn.add_argument("--workers", type=workers, metavar="N")
    tn.add_argument("--scheduler", metavar="tcp://HOST:8786")
    tn.add_argument("--quiet", action="store_true")
    tn.set_defaults(func=run_tune)


def _numbers(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}"
        ) from None
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"must be finite numbers > 0, got {text!r}")
    return values


def _fraction(text):
    value = positive(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"must be a fraction in (0, 1], got {text!r}")
    return value


def run_tune(args):
    from omnitrack.campaign import tuning
    from omnitrack.campaign.spec import load_campaign
    from omnitrack.design import tune

    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers is for the local cluster, not with --scheduler")
    candidates = tune.grid(
        args.r_scales, args.q_scales, args.gamma_fracs, args.kp_scales, args.kd_scales
    )
    box = load_campaign(args.uncertainty)
    load_robot(args.robot)

    def shown(i, n, e):
        if not args.quiet:
            what = (
                f"p95 error {1e3 * e.error_p95_m:.3f} mm, saturated p95 {e.saturated_p95:.3f}, "
                f"time lag p95 {e.lag_p95:.3f}"
                if e.status == "ok"
                else e.reason
            )
            print(f"[{i}/{n}] {e.candidate.name}: {e.status}: {what}", flush=True)

    settings = tuning.Settings(
        candidates,
        args.draws,
        args.max_saturated,
        args.max_energy_per_m,
        scheduler=args.scheduler,
        workers=args.workers,
        options=run_fields.from_args(args),
        max_lag=args.max_time_lag,
    )
    outcome = tuning.run(args.robot, box, args.out, settings, on_candidate=shown)
    print(tuning.summary_table(outcome))
    if outcome.chosen is None:
        raise RunError(
            f"no candidate meets the constraints (saturated p95 <= {args.max_saturated:g}, "
            f"energy <= {args.max_energy_per_m:g} J/m, time lag p95 <= {args.max_time_lag:g}); "
            f"see {args.out}/pareto.csv"
        )
    r = outcome.recheck
    assert r is not None  # a chosen design is always rechecked
    print(
        f"chosen {outcome.chosen.candidate.name}: wrote {outcome.chosen_path}, "
        f"{args.out}/chosen_gains.h, diff.txt, pareto.csv, pareto.png, provenance.json"
    )
    print(
        f"sampled at {1e3 * r.period_s:g} ms with the quantised gains: spectral radius "
        f"{r.spectral_radius:.6f}, poles within {r.worst_shift:.2e} of e^(pT) and "
        f"{r.quantisation_shift:.2e} of the real gains' loop"
    )
    return 0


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
    # read before the design is built: a header that cannot be read costs no solve
    actual = input_files.read_text(args.header, "C header")
    if "\0" in actual:
        # no text file holds one: a binary file, not a header that differs
        raise InputError(f"{args.header}: not a C header: it holds NUL bytes")
    gs = gains.build(load_robot(args.robot))
    _warn(gs)
    expected = header.generate(gs)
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
    w(f"{'max |error|':>12} {'headroom':>9} {'to rounding':>12}\n")
    for c in gs.constants:
        head = "-" if not np.isfinite(c.headroom_bits) else f"{c.headroom_bits:.2f} b"
        w(
            f"    {c.name:<18} {c.format:<8} {np.abs(c.value).max():12.6g} "
            f"{np.abs(c.error).max():12.3e} {head:>9} {c.boundary_lsb:8.2g} LSB\n"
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

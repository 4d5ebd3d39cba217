"""The text the `omnitrack hil` commands print for a run's metrics."""

from pathlib import Path

from omnitrack.logs import verdict


def summary(metrics: dict, out_dir: Path, plot: bool = True) -> str:
    m, x = metrics["mean_abs_error"], metrics["max_abs_error"]
    lines = [
        f"{metrics['scenario']}  controller={metrics['controller']}  plant={metrics['plant']}  "
        f"steps={metrics['steps']} ({metrics['simulated_s']:.1f} s)",
        f"  mean |e|   x {m[0]:.4g} m   y {m[1]:.4g} m   theta {m[2]:.4g} rad",
        f"  max |e|    x {x[0]:.4g} m   y {x[1]:.4g} m   theta {x[2]:.4g} rad",
        f"  energy     int U^T R U dt = {metrics['energy_uRu']:.4g}   electrical = "
        f"{metrics['energy_electrical_J']:.4g} J",
        f"  |u|        peak {metrics['peak_abs_u']:.3g}   saturated "
        f"{100 * metrics['saturated_fraction']:.1f} % of steps (limit {metrics['u_limit']:g})",
    ]
    if metrics.get("mean_path_error_m") is not None:
        lag = metrics.get("time_lag_s")
        lines.append(
            f"  path error mean {metrics['mean_path_error_m']:.4g} m   max "
            f"{metrics['max_path_error_m']:.4g} m (to the curve)   path clock "
            + (f"{lag:.3g} s behind" if lag is not None else "lag not carried")
        )
    if "door" in metrics:
        d = metrics["door"]
        lines.append(
            f"  door frame max path error {d['max_path_error_m']:.4g} m "
            f"(clearance {d['clearance_m']:.4g} m): {'passes' if d['passes'] else 'COLLIDES'}"
        )
    for f in metrics.get("faults", []):
        lines.append(f"  fault {f['kind']} at {f['start_s']:g} s: {fault_outcome(f)}")
    if metrics.get("failsafe", {}).get("tripped") and not metrics.get("faults"):
        lines.append(f"  failsafe tripped (causes 0x{metrics['failsafe']['causes']:05x})")
    lines.append(f"  real-time factor {metrics['link']['realtime_factor']:.1f}x")
    check = metrics.get("back_to_back")
    if check is not None:
        lines.append(
            f"  back-to-back {check['steps']} steps against the host build: "
            + (f"{check['differ']} differ" if check["differ"] else "the same bridges")
        )
    files = [f"{out_dir}/metrics.json"] + ([f"{out_dir}/tracking.png"] if plot else [])
    # the bench's verdict (logs/verdict.py), with the faults' outcomes and what the plant saw
    # strangers fail no run, but the line names them (they reach no score)
    strangers = verdict.strangers(metrics) if "link" in metrics else None
    lines.append(
        f"  {'ok' if metrics['ok'] else 'NOT OK'}: {', '.join(files)}"
        + (f"; {strangers}" if strangers else "")
    )
    return "\n".join(lines)


def fault_outcome(f: dict) -> str:
    """One fault's measured outcome against its bound, as a phrase."""
    verdict = "as stated" if f["passed"] else "NOT as stated"
    if f["expect"] == "failsafe":
        if f.get("trip_ms") is None:
            # a fault the log does not record has no measured bound either
            bound = f" within {f['bound_ms']:g} ms" if f.get("bound_ms") is not None else ""
            return f"failsafe expected{bound}: {f.get('note', 'no trip')}"
        return (
            f"failsafe in {f['trip_ms']:g} ms (bound {f['bound_ms']:g} ms), "
            f"{'held' if f.get('held') else 'NOT held'}: {verdict}"
        )
    if "recover_s" not in f:
        return f.get("note", "not measured")
    return (
        f"peak error {1000 * f['peak_error_m']:.3g} mm, back within "
        f"{1000 * f['error_bound_m']:g} mm after {f['recover_s']:.3g} s (bound {f['bound_s']:g} s)"
        + (f", {f['note']}" if f.get("note") else "")
        + f": {verdict}"
    )

"""The text the `omnitrack hil` commands print for a run's metrics."""

from pathlib import Path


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
    if "door" in metrics:
        d = metrics["door"]
        lines.append(
            f"  door frame max path error {d['max_path_error_m']:.4g} m "
            f"(clearance {d['clearance_m']:.4g} m): {'passes' if d['passes'] else 'COLLIDES'}"
        )
    lines.append(f"  real-time factor {metrics['realtime_factor']:.1f}x")
    files = [f"{out_dir}/metrics.json"] + ([f"{out_dir}/tracking.png"] if plot else [])
    lines.append(f"  {'ok' if metrics['ok'] else 'NOT OK'}: {', '.join(files)}")
    return "\n".join(lines)

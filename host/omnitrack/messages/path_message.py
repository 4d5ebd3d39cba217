"""path_t of a waypoint path: its quintic segments in the firmware's Q11.20 (hil/msg/path_t.lcm),
checked against what the firmware holds (protocol PATH_*)."""

from omnitrack.design import waypoints
from omnitrack.design.formats import Q20
from omnitrack.errors import InputError
from omnitrack.messages import protocol

INT32_LIMIT = 2**31


def path_message(types, rows, where: str):
    """path_t for waypoint rows [t, x, y, theta, xdot, ydot, thetadot]; `where` names them in
    errors."""
    segments = waypoints.build(rows).segments
    if len(segments) > protocol.PATH_MAX_SEGMENTS:
        raise InputError(
            f"{where}: {len(segments)} segments, the firmware holds {protocol.PATH_MAX_SEGMENTS}"
        )
    if waypoints.COEFFS != protocol.PATH_COEFFS:
        raise InputError(
            f"{where}: segments of {waypoints.COEFFS} coefficients, the firmware takes "
            f"{protocol.PATH_COEFFS}"
        )
    m = types.path_t()
    m.n_segments = len(segments)
    m.duration_us = [int(round(seg.duration_s * 1e6)) for seg in segments]
    shortest = protocol.PATH_MIN_DURATION_US
    if min(m.duration_us) < shortest or max(m.duration_us) >= INT32_LIMIT:
        raise InputError(
            f"{where}: segments must last {shortest / 1e6:g} s to {INT32_LIMIT // 10**6} s"
        )
    coeffs = [[[int(round(c * Q20)) for c in seg.coeff[k]] for seg in segments] for k in range(3)]
    if max(abs(c) for axis in coeffs for row in axis for c in row) >= INT32_LIMIT:
        raise InputError(f"{where}: a segment's coefficients exceed Q11.20")
    m.x_q20, m.y_q20, m.th_q20 = coeffs
    return m

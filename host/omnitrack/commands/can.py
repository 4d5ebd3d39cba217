"""`omnitrack can busload|bridge|dbc`: the CAN protocol's worst-case bus load, a gateway that
shows a CAN-attached controller on LCM, and the DBC of one node."""

import signal

from omnitrack.errors import InputError

# The values the firmware and the DBC can take: a flag beyond them is refused in one line, not
# computed with (a loop at 1e300 Hz, a bus at 2^63 bit/s).
LOOP_HZ_MIN, LOOP_HZ_MAX = 1.0, 10_000.0  # control periods of 1 s to 100 us
STEPS_MAX = 65535  # the firmware's --telemetry-every
BITRATE_MAX = 1_000_000  # classic CAN 2.0
COMPARE_MAX = 16383  # BRIDGES' compare signals are 14 bits


def add_parser(subparsers):
    parser = subparsers.add_parser("can", help="the CAN protocol (hil/msg/omnitrack.dbc)")
    sub = parser.add_subparsers(dest="can_command", required=True)

    p = sub.add_parser("busload", help="worst-case bus load per frame and in total, from the DBC")
    p.add_argument(
        "--loop-hz",
        type=_loop_hz,
        default=1000.0,
        help=f"control loop rate, {LOOP_HZ_MIN:g} to {LOOP_HZ_MAX:g} (default 1000)",
    )
    p.add_argument(
        "--telemetry-every",
        type=_steps,
        default=10,
        help="slow telemetry every N steps, as the firmware's option (default 10; 0: none)",
    )
    p.add_argument(
        "--bitrate",
        type=_bitrate,
        default=BITRATE_MAX,
        help=f"bit/s, 1 to {BITRATE_MAX} (default {BITRATE_MAX})",
    )
    p.set_defaults(func=run_busload)

    p = sub.add_parser("bridge", help="mirror a CAN-attached controller's frames to LCM and back")
    p.add_argument("--can-interface", choices=("slcan", "socketcan"), required=True)
    p.add_argument(
        "--can-channel",
        required=True,
        help="socket://127.0.0.1:PORT or a serial port for slcan, an interface for socketcan",
    )
    p.add_argument(
        "--lcm-url",
        default="udpm://239.255.76.67:7667?ttl=0",
        help="the LCM bus (default udpm://239.255.76.67:7667?ttl=0, routed to lo)",
    )
    p.add_argument("--prefix", default="", help="channel prefix of the LCM side")
    p.add_argument("--node", type=_node, default=1, help="the controller's node id (default 1)")
    p.add_argument(
        "--pwm-period",
        type=_pwm_period,
        default=4096,
        help=f"the controller's PWM period, to turn compares into duties, 1 to {COMPARE_MAX} "
        "(default 4096)",
    )
    p.add_argument("--duration", type=_positive, help="stop after S seconds (default: at Ctrl-C)")
    p.set_defaults(func=run_bridge)

    p = sub.add_parser(
        "dbc",
        help="the DBC of one node, whose identifiers carry its node id (for cantools, SavvyCAN)",
    )
    # checked by the command, not argparse: a bad id is one error line
    p.add_argument("--node", default="1", help="the node id (default 1, the bench's)")
    p.add_argument("-o", "--output", required=True, help="FILE.dbc")
    p.set_defaults(func=run_dbc)


def _shown(text: str) -> str:
    """A value as an error line quotes it: a 5000-digit one in part."""
    return repr(text) if len(text) <= 32 else repr(text[:32]) + f" ({len(text)} characters)"


def _number(text, kind, check, what):
    import argparse

    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {_shown(text)}") from None
    if not check(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {_shown(text)}")
    return value


def _positive(text):
    return _number(text, float, lambda v: 0 < v < float("inf"), "> 0")


def _loop_hz(text):
    return _number(
        text,
        float,
        lambda v: LOOP_HZ_MIN <= v <= LOOP_HZ_MAX,
        f"from {LOOP_HZ_MIN:g} to {LOOP_HZ_MAX:g} Hz (a control period of 100 us to 1 s, "
        "the firmware's range)",
    )


def _steps(text):
    return _number(text, int, lambda v: 0 <= v <= STEPS_MAX, f"a whole number 0..{STEPS_MAX}")


def _bitrate(text):
    return _number(
        text, int, lambda v: 1 <= v <= BITRATE_MAX, f"1..{BITRATE_MAX} (classic CAN's rates)"
    )


def _pwm_period(text):
    return _number(
        text, int, lambda v: 1 <= v <= COMPARE_MAX, f"1..{COMPARE_MAX} (BRIDGES' 14-bit compare)"
    )


def _node(text):
    from omnitrack.messages.can_frames import NODE_MAX

    return _number(text, int, lambda v: 0 <= v <= NODE_MAX, f"a node id 0..{NODE_MAX}")


def run_busload(args):
    from omnitrack.messages import busload

    print(busload.table(args.loop_hz, args.telemetry_every, args.bitrate))
    return 0


def run_dbc(args):
    from omnitrack.messages import can_dbc, can_frames

    try:
        node = can_dbc.check_node(int(args.node))
    except (ValueError, InputError):
        raise InputError(
            f"--node: a CAN node id is 0..{can_frames.NODE_MAX}, got {_shown(args.node)}"
        ) from None
    can_dbc.write(node, args.output)
    print(f"wrote {args.output}: node {node}'s frames, identifiers {node} << 5 | command")
    return 0


def _check_local(args):
    url = args.lcm_url
    if not (url.startswith("udpm://239.") and "ttl=0" in url) and not url.startswith("memq://"):
        raise InputError(
            f"--lcm-url must be a multicast group with ttl=0 (routed to lo), got {url!r}"
        )
    ch = args.can_channel
    if (
        args.can_interface == "slcan"
        and ch.startswith("socket://")
        and not ch.startswith("socket://127.")
    ):
        raise InputError(f"--can-channel: SLCAN over TCP stays on 127.0.0.1, got {ch!r}")


def run_bridge(args):
    import can

    from omnitrack.hil.can_bridge import CanBridge

    _check_local(args)
    try:
        if args.can_interface == "slcan":
            bus = can.Bus(
                interface="slcan", channel=args.can_channel, bitrate=1_000_000, sleep_after_open=0
            )
        else:
            bus = can.Bus(interface="socketcan", channel=args.can_channel)
    except (can.CanError, OSError, ValueError) as exc:
        raise InputError(f"cannot open {args.can_interface} {args.can_channel}: {exc}") from None
    try:
        bridge = CanBridge(
            bus, args.lcm_url, args.prefix, node=args.node, pwm_period=args.pwm_period
        )
        signal.signal(signal.SIGTERM, lambda *_: bridge.stop())
        counts = bridge.run(args.duration)
    finally:
        bus.shutdown()
    print(
        f"bridge: {counts['to_lcm']} messages to LCM, {counts['to_can']} frames to CAN, "
        f"{counts['bad_frames']} refused"
        + (f", {counts['fault_records']} fault records" if counts["fault_records"] else "")
        + (", the CAN link closed" if bridge.closed else "")
    )
    return 0

"""The firmware's run-time fixed-point formats, for every host module that converts to or from
them: Q11.20 for positions, speeds, accelerations and u, Q3.28 for angles. Their fraction bits
have one home, hil/msg/protocol.toml's [format] (firmware/core/ot_types.h takes them from the
same file); read here from the file itself, so that the gain design needs no build."""

from omnitrack import project, tomlfile
from omnitrack.errors import InputError

PROTOCOL = project.path("hil", "msg", "protocol.toml")


def _fraction_bits(name: str) -> int:
    table = tomlfile.load(PROTOCOL, "protocol constants").get("format", {})
    bits = table.get(name) if isinstance(table, dict) else None
    if isinstance(bits, bool) or not isinstance(bits, int) or not 0 < bits < 32:
        raise InputError(f"{PROTOCOL}: format.{name}: fraction bits 1..31, got {bits!r}")
    return bits


Q20 = 1 << _fraction_bits("q20")
Q28 = 1 << _fraction_bits("q28")

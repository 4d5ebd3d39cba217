"""The DBC of one CAN node. hil/msg/omnitrack.dbc gives node 0's identifiers, and node N's
frames carry N << 5 on top of them (docs/interfaces.md), so a tool that decodes a log with a
DBC alone (cantools, SavvyCAN, PlotJuggler) needs the node's own: the same database through
cantools, every frame id shifted."""

from cantools.database.can import Bus, Database

from omnitrack.atomic_files import write_text_atomic
from omnitrack.errors import InputError
from omnitrack.messages import can_frames


def check_node(node) -> int:
    if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node <= can_frames.NODE_MAX:
        raise InputError(f"a CAN node id is 0..{can_frames.NODE_MAX}, got {node!r}")
    return node


def for_node(node: int) -> str:
    """The DBC text of node `node`."""
    check_node(node)
    can_frames.database()  # a missing build is one error line
    # a database of its own: the shared one stays node 0's
    db = Database()
    db.add_dbc_file(str(can_frames.dbc_path()))
    for m in db.messages:
        m.frame_id = (node << can_frames.NODE_SHIFT) | m.frame_id
    # the file's comment names the node its identifiers are for
    for i, bus in enumerate(db.buses):
        if bus.comment:
            comment = bus.comment.replace("(node 0 here;", f"(node {node} here;")
            db.buses[i] = Bus(bus.name, comment, bus.baudrate, bus.fd_baudrate)
    db.refresh()
    # the signals in the source's order, not cantools' default (by start bit, reversed)
    return db.as_dbc_string(sort_signals=None, sort_attribute_signals=None)


def write(node: int, path) -> None:
    write_text_atomic(path, for_node(node))

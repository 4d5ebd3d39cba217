"""Streams an LCM log of one run as control steps, pairing the firmware's telemetry of step k
with the plant's true state at t_k. Memory stays bounded: only unpaired messages are held."""

import dataclasses
import struct

from omnitrack.logs.malformed import Malformed
from omnitrack.logs.reader import LogEvents
from omnitrack.messages import lcmtypes, protocol
from omnitrack.messages.registry import MalformedMessage, decode_exact, fixed_size

WINDOW = 4096  # steps whose first messages are kept to tell a replay from a second sender
_SESSION_SEQ = struct.Struct(">qi")  # actuators_t: session and seq after fingerprint and utime


@dataclasses.dataclass
class Step:
    seq: int
    telemetry: object  # telemetry_t of step seq
    plant: object  # plant_state_t at t_seq
    log_utime: int  # logger's receive time of the later of the two, microseconds
    telemetry_data: bytes = b""  # the encoded messages the two were decoded from
    plant_data: bytes = b""


class RunLog:
    """One pass over a log: call steps() once; info, final_plant and duplicates are set as it
    goes."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.events = LogEvents(self.path, progress=progress)  # truncated_at is known after steps()
        self.types = lcmtypes.load()
        self.info = None  # bench_info_t
        self.final_plant = None  # plant_state_t with the highest seq
        self.duplicates = 0  # identical repeats: a replayed answer
        # Messages of another session (not this run's: ignored), and second messages for one
        # step that differ from the first (a second sender): either makes the run not ok.
        self.foreign = 0
        self.conflicts = 0
        self.unsolicited = []  # the supervisor's actuators_t sent between samples (seq -1)
        # bodies that are not one message of their fingerprint's type: skipped
        self.malformed = Malformed(self.path)

    def steps(self):
        t = self.types
        unsolicited_seq = protocol.ACTUATORS_UNSOLICITED_SEQ  # read once: the loop is hot
        # messages are told apart by their type's fingerprint, so any channel names will do
        decoders = {
            cls._get_packed_fingerprint(): (kind, cls)
            for kind, cls in (
                ("TELEMETRY", t.telemetry_t),
                ("PLANT", t.plant_state_t),
                ("BENCH", t.bench_info_t),
                ("ACTUATORS", t.actuators_t),
            )
        }
        pending: dict[str, dict] = {"TELEMETRY": {}, "PLANT": {}}
        paired_max = -1  # steps complete in seq order: later copies of them are repeats
        # the bytes of each step's first message per kind, for the last WINDOW steps
        first: dict[str, dict[int, bytes]] = {"TELEMETRY": {}, "PLANT": {}, "ACTUATORS": {}}
        actuators_size = fixed_size(t.actuators_t)
        for event in self.events:
            entry = decoders.get(event.data[:8])
            if entry is None:
                continue
            kind, cls = entry
            if kind == "ACTUATORS":
                # Most of a log: judged from its header alone (utime, session, seq), and its
                # bytes; decoded only when it answers no sample.
                if len(event.data) != actuators_size:
                    self.malformed.add(event.channel)
                    continue
                session, seq = _SESSION_SEQ.unpack_from(event.data, 16)
                if self.info is not None and session != self.info.session:
                    self.foreign += 1
                    continue
                if seq == unsolicited_seq:
                    self.unsolicited.append(decode_exact(cls, event.data))
                    continue
                seen = first[kind]
                if seq in seen:
                    self.conflicts += seen[seq] != event.data
                else:
                    seen[seq] = event.data
                    seen.pop(seq - WINDOW, None)  # steps come in order: forget the old ones
                continue
            try:
                msg = decode_exact(cls, event.data)
            except MalformedMessage:
                self.malformed.add(event.channel)
                continue
            if kind == "BENCH":
                if self.info is None:
                    self.info = msg
                elif msg.session != self.info.session:
                    self.foreign += 1
                continue
            # Before the bench's own message (only the plant's first state precedes it) the
            # session is not known yet; that state is checked when it pairs.
            if self.info is not None and msg.session != self.info.session:
                self.foreign += 1
                continue
            seen = first[kind]
            body = event.data
            if msg.seq in seen:
                if seen[msg.seq] != body:
                    self.conflicts += 1
                continue_pairing = False
            else:
                seen[msg.seq] = body
                seen.pop(msg.seq - WINDOW, None)
                continue_pairing = True
            if not continue_pairing:
                self.duplicates += 1
                continue
            if kind == "PLANT" and (self.final_plant is None or msg.seq > self.final_plant.seq):
                self.final_plant = msg
            other = "PLANT" if kind == "TELEMETRY" else "TELEMETRY"
            if msg.seq in pending[other]:
                pair = ((msg, body), pending[other].pop(msg.seq))
                (tel, tel_body), (plant, plant_body) = pair if kind == "TELEMETRY" else pair[::-1]
                paired_max = max(paired_max, msg.seq)
                if self.info is not None and plant.session != self.info.session:
                    self.foreign += 1  # a state that preceded the bench's message
                    continue
                yield Step(msg.seq, tel, plant, event.timestamp, tel_body, plant_body)
            elif msg.seq in pending[kind] or msg.seq <= paired_max:
                self.duplicates += 1
            else:
                pending[kind][msg.seq] = (msg, body)

"""Streams an LCM log of one run as control steps, pairing the firmware's telemetry of step k
with the plant's true state at t_k. Memory stays bounded: only unpaired messages are held."""

import dataclasses

from omnitrack.logs.reader import LogEvents
from omnitrack.messages import lcmtypes


@dataclasses.dataclass
class Step:
    seq: int
    telemetry: object  # telemetry_t of step seq
    plant: object  # plant_state_t at t_seq
    log_utime: int  # logger's receive time of the later of the two, microseconds


class RunLog:
    """One pass over a log: call steps() once; info, final_plant and duplicates are set as it
    goes."""

    def __init__(self, path, progress=False):
        self.path = str(path)
        self.events = LogEvents(self.path, progress=progress)  # truncated_at is known after steps()
        self.types = lcmtypes.load()
        self.info = None  # bench_info_t
        self.final_plant = None  # plant_state_t with the highest seq
        self.duplicates = 0

    def steps(self):
        t = self.types
        # messages are told apart by their type's fingerprint, so any channel names will do
        decoders = {
            cls._get_packed_fingerprint(): (kind, cls.decode)
            for kind, cls in (
                ("TELEMETRY", t.telemetry_t),
                ("PLANT", t.plant_state_t),
                ("BENCH", t.bench_info_t),
            )
        }
        pending: dict[str, dict] = {"TELEMETRY": {}, "PLANT": {}}
        paired_max = -1  # steps complete in seq order: later copies of them are repeats
        for event in self.events:
            entry = decoders.get(event.data[:8])
            if entry is None:
                continue
            kind, decode = entry
            msg = decode(event.data)
            if kind == "BENCH":
                if self.info is None:
                    self.info = msg
                continue
            if kind == "PLANT" and (self.final_plant is None or msg.seq > self.final_plant.seq):
                self.final_plant = msg
            other = "PLANT" if kind == "TELEMETRY" else "TELEMETRY"
            if msg.seq in pending[other]:
                partner = pending[other].pop(msg.seq)
                tel, plant = (msg, partner) if kind == "TELEMETRY" else (partner, msg)
                paired_max = max(paired_max, msg.seq)
                yield Step(msg.seq, tel, plant, event.timestamp)
            elif msg.seq in pending[kind] or msg.seq <= paired_max:
                self.duplicates += 1
            else:
                pending[kind][msg.seq] = msg

"""Streams an LCM log of one run as control steps, pairing the firmware's telemetry of step k
with the plant's true state at t_k. Memory stays bounded: only unpaired messages are held."""

import dataclasses

import lcm

from omnitrack.errors import UserError
from omnitrack.hil import lcmtypes


@dataclasses.dataclass
class Step:
    seq: int
    telemetry: object      # telemetry_t of step seq
    plant: object          # plant_state_t at t_seq
    log_utime: int         # logger's receive time of the later of the two, microseconds


class RunLog:
    """One pass over a log: call steps() once; info, final_plant and duplicates are set as it goes."""

    def __init__(self, path):
        self.path = str(path)
        try:
            self._log = lcm.EventLog(self.path, "r")
        except (OSError, IOError) as exc:
            raise UserError(f"{self.path}: cannot open LCM log: {exc}") from None
        self.types = lcmtypes.load()
        self.info = None            # bench_info_t
        self.final_plant = None     # plant_state_t with the highest seq
        self.duplicates = 0

    def steps(self):
        t = self.types
        decoders = {"TELEMETRY": t.telemetry_t.decode, "PLANT": t.plant_state_t.decode,
                    "BENCH": t.bench_info_t.decode}
        pending = {"TELEMETRY": {}, "PLANT": {}}
        paired_max = -1     # steps complete in seq order: later copies of them are repeats
        try:
            for event in self._log:
                kind = next((k for k in decoders if event.channel.endswith(k)), None)
                if kind is None:
                    continue
                msg = decoders[kind](event.data)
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
        except (ValueError, OSError) as exc:
            raise UserError(f"{self.path}: unreadable LCM log: {exc}") from None
        finally:
            self._log.close()

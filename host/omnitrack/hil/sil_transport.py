"""SIL: the firmware's portable parts run inside the plant's process (omnitrack-plant --sil), with
no transport between them and no firmware process. The bench's own messages (BENCH, PATH, RUN)
still reach the plant over LCM, which hands RUN and PATH to the firmware through the LCM link's
conversions; the plant logs the same channels as in an LCM run."""

from omnitrack.hil.lcm_transport import LcmTransport


class SilTransport(LcmTransport):
    name = "sil"
    # the target is linked into the plant: the bench starts no firmware process
    in_process_target = True

    def plant_args(self, prefix: str) -> list[str]:
        return [*self.join_args(prefix), "--sil"]

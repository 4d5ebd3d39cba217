"""Draws the progress of bench runs on stderr: one line rewritten in place on a terminal (all
runs on it when they go in parallel), a line per tenth of a run otherwise (a log file)."""

import shutil
import sys
import threading

from omnitrack.hil.request import Progress


def _text(p: Progress) -> str:
    return f"{p.label}: step {p.step}/{p.steps} ({100.0 * p.step / max(p.steps, 1):5.1f} %)"


def _short(p: Progress) -> str:
    return f"{p.label} {100.0 * p.step / max(p.steps, 1):3.0f} %"


class ProgressDisplay:
    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self._runs: dict[str, Progress] = {}
        self._deciles: dict[str, int] = {}
        self._width = 0
        self._lock = threading.Lock()  # parallel runs report from their own threads

    def show(self, p: Progress) -> None:
        if not self.enabled:
            return
        with self._lock:
            pct = 100.0 * p.step / max(p.steps, 1)
            if self.tty:
                self._runs[p.label] = p
                runs = list(self._runs.values())
                line = "  " + (_text(runs[0]) if len(runs) == 1 else " | ".join(map(_short, runs)))
                # one terminal line, or the carriage return no longer redraws it
                line = line[: shutil.get_terminal_size().columns - 1]
                self.stream.write("\r" + line.ljust(self._width))
                self._width = len(line)
            elif int(pct // 10) > self._deciles.get(p.label, -1):
                self._deciles[p.label] = int(pct // 10)
                self.stream.write(f"  {p.label}: step {p.step}/{p.steps} ({pct:.0f} %)\n")
            self.stream.flush()

    def finish(self, label: str | None = None) -> None:
        """Forgets `label` (or every run) and ends the line drawn so far, so that what is
        printed next starts on a line of its own; runs still going are drawn on their next step."""
        if not self.enabled:
            return
        with self._lock:
            if label is None:
                self._runs.clear()
            else:
                self._runs.pop(label, None)
            if self.tty and self._width:
                self.stream.write("\n")
                self.stream.flush()
                self._width = 0

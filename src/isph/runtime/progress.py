"""Progress of a run: a live bar on a terminal, a line every few percent in a log file.

On a terminal (stderr is a TTY) the bar is tqdm's, redrawn at most 10 times a second. Into a
file or a pipe (a batch job's log) one line is printed each time the run passes another
``LOG_PERCENT`` of its simulated time, or ``LOG_SECONDS`` of wall time, whichever comes first:
a 17,000-step run then logs about 20 lines rather than 17,000 redraws.
"""

from __future__ import annotations

import sys
import time

#: a log line each time the run passes another 5% of t_end ...
LOG_PERCENT = 5.0
#: ... or after this many wall seconds without one
LOG_SECONDS = 300.0


def _clock(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 \
        else f"{seconds // 60:02d}:{seconds % 60:02d}"


class Progress:
    """Progress over simulated time from ``t0`` to ``t_end``; ``update(t, note)`` after each step."""

    def __init__(self, t_end: float, t0: float = 0.0, enabled: bool = True, stream=None):
        self.t_end, self.t0 = float(t_end), float(t0)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self._bar = None
        self._start = time.perf_counter()
        self._last_line = self._start
        self._next_percent = (int(100.0 * t0 / t_end / LOG_PERCENT) + 1) * LOG_PERCENT if t_end > 0 else 100.0
        if not enabled:
            return
        isatty = getattr(self.stream, "isatty", None)
        if isatty is not None and isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=t_end, initial=t0, unit="s", dynamic_ncols=True, file=self.stream, mininterval=0.1,
                             bar_format="{l_bar}{bar}| t = {n:.4f}/{total:.4g} s [{elapsed}<{remaining}{postfix}]")

    def update(self, t: float, note: str = "") -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(t - self._bar.n)
            self._bar.set_postfix_str(note, refresh=False)
            return
        now = time.perf_counter()
        percent = 100.0 * t / self.t_end if self.t_end > 0 else 100.0
        if percent + 1e-9 < self._next_percent and now - self._last_line < LOG_SECONDS:
            return
        while self._next_percent <= percent + 1e-9:
            self._next_percent += LOG_PERCENT
        elapsed = now - self._start
        done = (t - self.t0) / max(self.t_end - self.t0, 1e-300)
        left = elapsed * (1.0 - done) / done if done > 0 else float("nan")
        eta = _clock(left) if left == left else "?"
        print(f"t = {t:.4g}/{self.t_end:.4g} s ({percent:3.0f}%), {_clock(elapsed)} elapsed, {eta} to go"
              + (f", {note}" if note else ""), file=self.stream, flush=True)
        self._last_line = now

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

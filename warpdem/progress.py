"""A small text progress bar with ETA (stderr), shown only when asked for."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """``ProgressBar(total_steps)``; ``update(done, sim_time)``; ``close()``."""

    def __init__(self, total: int, enabled: bool = True, stream=None, min_interval: float = 0.5):
        self.total = max(1, int(total))
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.last = 0.0
        self.min_interval = min_interval
        self.width = 30

    def update(self, done: int, sim_time: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < self.min_interval and done < self.total:
            return
        self.last = now
        frac = min(1.0, done / self.total)
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        filled = int(self.width * frac)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(
            f"\r[{bar}] {100 * frac:5.1f}%  step {done}/{self.total}  t = {sim_time:.4g} s  "
            f"elapsed {_fmt(elapsed)}  ETA {_fmt(eta)} "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(seconds: float) -> str:
    if seconds != seconds:
        return "--:--"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"

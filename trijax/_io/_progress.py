"""One progress meter for every long phase (optimise, refine, sweep)."""

from __future__ import annotations

import sys
import time


class Progress:
    """A status line on stderr: `name [#####.....] done/total unit, rate, time left, status`.

    On a terminal the line is rewritten in place, at most five times a second; elsewhere (a
    log file, a pipe) one line is printed each time another tenth of `total` is done, and at
    the end. `start` is the amount already done when the meter starts (a resumed run), so
    that the rate and the time left count only this run's work. Disabled, it prints nothing.
    """

    WIDTH = 24

    def __init__(self, name: str, total: int, *, unit: str = "steps", enabled: bool = True, start: int = 0,
                 stream=None):
        self.name, self.total, self.unit, self.enabled = name, max(int(total), 1), unit, enabled
        self.stream = sys.stderr if stream is None else stream
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start, self.t0 = int(start), time.perf_counter()
        self.last_draw = 0.0
        self.next_mark = self._mark_after(self.start)
        self.done = int(start)
        self.status = ""
        self._last = None  # (done, status) of the last line drawn

    def _mark_after(self, done):
        tenth = self.total / 10.0
        return (int(done / tenth) + 1) * tenth

    def update(self, done: int, status: str = "") -> None:
        """Report `done` of `total`; `status` is appended to the line."""
        self.done, self.status = int(done), status
        if not self.enabled:
            return
        if self.tty:
            now = time.perf_counter()
            if now - self.last_draw >= 0.2:
                self.last_draw = now
                self._draw(end="")
        elif self.done >= self.next_mark:
            self.next_mark = self._mark_after(self.done)
            self._draw(end="\n")

    def close(self, status: str | None = None) -> None:
        """The final line (always printed when enabled, ending the terminal line)."""
        if status is not None:
            self.status = status
        if self.enabled and (self.tty or (self.done, self.status) != self._last):
            self._draw(end="\n")  # a log does not get the last line twice

    def line(self) -> str:
        filled = int(self.WIDTH * min(self.done, self.total) / self.total)
        elapsed = time.perf_counter() - self.t0
        work = self.done - self.start
        rate = work / elapsed if elapsed > 0 and work > 0 else float("nan")
        left = (self.total - self.done) / rate if rate == rate and rate > 0 else float("nan")
        timing = f"{rate:.3g} {self.unit}/s, {left:.0f} s left" if rate == rate else "starting"
        text = (f"{self.name} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {self.done}/{self.total} {self.unit}, "
                f"{timing}")
        return text + (f", {self.status}" if self.status else "")

    def _draw(self, end: str) -> None:
        self._last = (self.done, self.status)
        self.stream.write(("\r" if self.tty else "") + self.line() + ("   " if self.tty else "") + end)
        self.stream.flush()


class Phases:
    """Timing lines of a job's phases on stderr: `[  12.3 s] optimise: 300 steps ... 9.8 s`.

    `start(name, what)` announces a phase (on a terminal the line is completed in place when
    the phase ends; elsewhere it is printed whole at the end, so a log holds one line per
    phase); `stop(detail)` prints its time. `seconds` maps each phase name to its total time
    (phases met twice add up), for reports and benchmarks. Disabled, it prints nothing but
    still times."""

    def __init__(self, enabled: bool = True, stream=None, t0: float | None = None):
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter() if t0 is None else t0
        self.seconds: dict[str, float] = {}
        self._open = None

    def start(self, name: str, what: str) -> None:
        if self._open is not None:
            self.stop()
        self._open = (name, what, time.perf_counter())

    def stop(self, detail: str = "") -> float:
        if self._open is None:
            return 0.0
        name, what, t = self._open
        self._open = None
        now = time.perf_counter()
        dt = now - t
        self.seconds[name] = self.seconds.get(name, 0.0) + dt
        if self.enabled:
            self.stream.write(f"[{t - self.t0:7.1f} s] {name}: {what}{(', ' + detail) if detail else ''}"
                              f" ... {dt:.1f} s\n")
            self.stream.flush()
        return dt

    def add(self, name: str, seconds: float) -> None:
        """Account `seconds` to phase `name` without a line (a phase timed elsewhere)."""
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

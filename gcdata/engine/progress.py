"""Progress of a batch on stderr: tqdm bars on a terminal, plain periodic lines anywhere else."""
from __future__ import annotations

import sys
import threading
import time


class Progress:
    """Assets and work units done, shown on ``stream`` (stderr).

    On a terminal: two tqdm bars. Anywhere else (a log file, a pipe, CI) tqdm's carriage returns and cursor moves
    would fill the log, and tqdm has no plain-line mode, so a line such as ``assets 3/8, units 20/48, 12 s`` is
    written at most every ``interval_s`` while work is done, and once at the end. ``enabled=False`` (``--quiet``)
    shows no progress; :meth:`write` (warnings, failures) prints in every case. Thread-safe."""

    def __init__(self, total_jobs: int, done_jobs: int, total_units: int, enabled: bool = True, stream=None,
                 interval_s: float = 10.0):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.total_jobs, self.jobs, self.total_units, self.units = total_jobs, done_jobs, total_units, 0
        self.interval_s = interval_s
        self._lock = threading.Lock()
        self._t0 = self._last = time.monotonic()
        isatty = getattr(self.stream, "isatty", None)
        self._bars = None
        if enabled and isatty is not None and isatty():
            from tqdm import tqdm

            self._bars = (
                tqdm(total=total_jobs, initial=done_jobs, desc="assets", unit="asset", position=0, file=self.stream,
                     dynamic_ncols=True),
                tqdm(total=total_units, desc="units ", unit="unit", disable=total_units == 0, position=1,
                     file=self.stream, dynamic_ncols=True))

    def line(self) -> str:
        units = f"units {self.units}/{self.total_units}, " if self.total_units else ""  # (a task without units)
        return f"assets {self.jobs}/{self.total_jobs}, {units}{time.monotonic() - self._t0:.0f} s"

    def _advance(self, jobs: int, units: int) -> None:
        with self._lock:
            self.jobs += jobs
            self.units += units
            if self._bars is not None:
                if jobs:
                    self._bars[0].update(jobs)
                if units:
                    self._bars[1].update(units)
            elif self.enabled and time.monotonic() - self._last >= self.interval_s:
                self._last = time.monotonic()
                print(self.line(), file=self.stream, flush=True)

    def job_done(self, n: int = 1) -> None:
        self._advance(n, 0)

    def units_done(self, n: int = 1) -> None:
        self._advance(0, n)

    def write(self, text: str) -> None:
        """A message (warning, failure) on its own lines, above the bars on a terminal."""
        with self._lock:
            if self._bars is not None:
                from tqdm import tqdm

                tqdm.write(text, file=self.stream)
            else:
                print(text, file=self.stream, flush=True)

    def close(self) -> None:
        with self._lock:
            if self._bars is not None:
                for bar in reversed(self._bars):
                    bar.close()
            elif self.enabled:
                print(self.line(), file=self.stream, flush=True)

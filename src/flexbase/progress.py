"""A progress line on stderr for long work made of many parts (sweep cases, study samples, animation frames)."""

from __future__ import annotations

import sys
import time


class Progress:
    """A progress line on stderr: tasks done of total, failures, and the estimated time left.

    On a terminal it is rewritten in place; elsewhere a line is written at
    every tenth of the work and at the end, so logs stay short.  ``counted``
    names the tasks :meth:`update` counts apart (default ``failed``).
    """

    def __init__(self, label: str, total: int, stream=None, counted: str = "failed"):
        self.label, self.total, self.done, self.failed, self.counted = label, total, 0, 0, counted
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty()
        self.start = time.perf_counter()
        self._tenth = 0

    def update(self, failed: bool) -> None:
        """Count one finished task (``failed``: it is one of those counted apart, e.g. it did not succeed)."""
        self.done += 1
        self.failed += int(failed)
        tenth = 10 * self.done // max(self.total, 1)
        final = self.done >= self.total
        if not (self.live or final or tenth > self._tenth):
            return
        self._tenth = tenth
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        line = (f"{self.label}: {self.done}/{self.total} done, {self.failed} {self.counted}, "
                f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s")
        self.stream.write(("\r" + line if self.live else line) + ("\n" if final or not self.live else ""))
        self.stream.flush()

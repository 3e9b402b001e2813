"""The one progress bar of the commands (``survey``, ``evaluate``): on stderr, a redrawn line on a terminal
and a plain line per 10 % otherwise (so logs of a batch run stay short), silent when disabled
(``--no-progress``, alias ``--quiet``)."""

from __future__ import annotations

import sys
import time
from typing import Optional, TextIO

WIDTH = 30


class Progress:
    """``Progress(total, label)``; ``update(done, failed=0, note="")`` after each item; ``close()`` at the end
    (clears a half-drawn terminal line)."""

    def __init__(self, total: int, label: str, stream: Optional[TextIO] = None, enabled: bool = True, unit: str = "walks"):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and total > 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self.last_decile = -1
        self.open_line = False

    def line(self, done: int, failed: int = 0, note: str = "") -> str:
        """The text of the bar after ``done`` items."""
        frac = min(1.0, done / self.total) if self.total else 1.0
        elapsed = time.monotonic() - self.start
        eta = elapsed / done * (self.total - done) if done else 0.0
        bar = "#" * int(round(frac * WIDTH))
        fail = f", {failed} failed" if failed else ""
        text = f"{self.label} [{bar:<{WIDTH}}] {done}/{self.total} {self.unit}{fail}, {elapsed:.0f} s, eta {eta:.0f} s"
        return f"{text}  {note}" if note else text

    def update(self, done: int, failed: int = 0, note: str = "") -> None:
        if not self.enabled:
            return
        text = self.line(done, failed, note)
        if self.tty:
            end = "\n" if done >= self.total else ""
            self.stream.write("\r" + text[:150].ljust(150 if self.open_line else 0) + end)
            self.open_line = not end
            self.stream.flush()
            return
        decile = int(min(1.0, done / self.total) * 10)
        if decile != self.last_decile or done >= self.total:
            self.last_decile = decile
            self.stream.write(text + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self.open_line:
            self.stream.write("\n")
            self.stream.flush()
            self.open_line = False

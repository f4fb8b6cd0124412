"""Progress of a running plant: sim time against duration, and the real-time factor.

Why a file: the orchestrating process (``quadsil run`` & co., :func:`sim_node.rig.sil.run_sil`)
would need a DDS participant of its own to read ``/clock`` or ``odom``, and
either subscription costs the 1 kHz loop (``/clock`` is only published while
read; a third KEEP_ALL ``odom`` reader is one more acknowledgement per step).
Instead the plant (parameter ``progress_path``) rewrites one small JSON file
a few times a second of wall time (:class:`ProgressWriter`: one integer
compare per step, a clock read every :data:`CHECK_EVERY` steps, an atomic
rename every :data:`WRITE_PERIOD_S` on a thread of its own), and the orchestrator polls it while it
waits for the plant (:func:`wait_reporting`).  Nothing goes into the logs.

File: ``{"k": steps done, "n": steps planned, "h": step [s], "wall_s": wall time since
stepping started [s], "done": bool}``.

:class:`ProgressPrinter` shows it: on a terminal one line updated in place
(``\\r``), otherwise a line every :data:`LINE_PERIOD_S` seconds and one at the end.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, TextIO

#: The plant looks at the clock every this many steps ...
CHECK_EVERY = 100
#: ... and rewrites the progress file when this much wall time [s] has passed.
WRITE_PERIOD_S = 0.25
#: The orchestrator polls the file this often [s].
POLL_PERIOD_S = 0.25
#: Not on a terminal: one progress line per this many wall seconds.
LINE_PERIOD_S = 5.0


@dataclass(frozen=True)
class Progress:
    """One progress report: steps done ``k`` of ``n`` at step ``h`` [s], after ``wall_s`` [s]."""

    k: int
    n: int
    h: float
    wall_s: float
    done: bool = False

    @property
    def sim_s(self) -> float:
        return self.k * self.h

    @property
    def duration_s(self) -> float:
        return self.n * self.h

    @property
    def real_time_factor(self) -> float | None:
        """Sim seconds per wall second so far (None before the first step)."""
        return self.sim_s / self.wall_s if self.wall_s > 0.0 and self.k > 0 else None

    def text(self) -> str:
        """``sim 12.30 / 20.00 s (62 %), 2.45x real time``."""
        pct = 100.0 * self.k / self.n if self.n else 100.0
        rtf = self.real_time_factor
        return (f"sim {self.sim_s:.2f} / {self.duration_s:.2f} s ({pct:3.0f} %)"
                + (f", {rtf:.2f}x real time" if rtf is not None else ""))


class ProgressWriter:
    """Plant side: call :meth:`start` when stepping starts, :meth:`tick` when the step count
    reaches :attr:`next_k`, :meth:`finish` at the end.  ``path`` '' or None: off (``next_k`` -1).

    ``background``: the writes between start and finish happen on a thread of their own at normal
    scheduling (:class:`_Writer`), so a realtime loop's thread never waits for the file system (a write
    and rename here took 0.3 ms typically and 3 ms in one of a hundred; inline, each one made the
    controller's answer to that sample late).  The first and the last write are made by the caller.
    """

    def __init__(self, path: str | os.PathLike | None, n_steps: int, h: float, background: bool = False) -> None:
        self.path = Path(path) if path else None
        self.n, self.h = int(n_steps), float(h)
        self.next_k = -1
        self._t0 = 0.0
        self._next_write = 0.0
        self._background = background
        self._writer: _Writer | None = None

    def start(self) -> None:
        if self.path is None:
            return
        self._t0 = time.monotonic()
        self._next_write = self._t0 + WRITE_PERIOD_S
        self.write(0)
        self.next_k = CHECK_EVERY
        if self._background:
            self._writer = _Writer(self.write)

    def tick(self, k: int) -> None:
        """Steps done: ``k``; writes the file if :data:`WRITE_PERIOD_S` passed since the last write."""
        self.next_k = k + CHECK_EVERY
        now = time.monotonic()
        if now >= self._next_write:
            self._next_write = now + WRITE_PERIOD_S
            if self._writer is not None:
                self._writer.put(k)
            else:
                self.write(k)

    def finish(self, k: int) -> None:
        if self.path is not None:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
            self.write(k, done=True)
            self.next_k = -1

    def write(self, k: int, done: bool = False) -> None:
        """Atomically replace the file (a reader never sees half of it); an OSError is ignored
        (progress is a courtesy: it never stops a run)."""
        assert self.path is not None
        data = json.dumps({"k": int(k), "n": self.n, "h": self.h, "wall_s": time.monotonic() - self._t0,
                           "done": bool(done)})
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            tmp.write_text(data)
            os.replace(tmp, self.path)
        except OSError:
            pass


class _Writer:
    """A daemon thread that calls ``write(k)`` with the newest ``k`` handed to :meth:`put` (older ones
    not yet written are dropped: only the newest progress matters).  The thread puts itself under normal
    scheduling first (a realtime node's threads are SCHED_FIFO, and a thread inherits its creator's
    policy): any of the loop's threads preempts it."""

    def __init__(self, write: Callable[[int], None]) -> None:
        self._write = write
        self._cv = threading.Condition()
        self._k: int | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="progress", daemon=True)
        self._thread.start()

    def put(self, k: int) -> None:
        with self._cv:
            self._k = k
            self._cv.notify()

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (a pending write is dropped: the caller writes the final report)."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))    # this thread only (Linux)
        except (AttributeError, OSError):
            pass
        while True:
            with self._cv:
                while self._k is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                k, self._k = self._k, None
            self._write(k)


def read_progress(path: str | os.PathLike) -> Progress | None:
    """The last report in ``path``, or None (not there yet, unreadable, not a progress report)."""
    try:
        d = json.loads(Path(path).read_text())
        p = Progress(int(d["k"]), int(d["n"]), float(d["h"]), float(d["wall_s"]), bool(d.get("done", False)))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if p.n < 0 or p.k < 0 or not (math.isfinite(p.h) and p.h > 0.0) or not math.isfinite(p.wall_s):
        return None
    return p


def wait_reporting(proc: subprocess.Popen, timeout: float, path: str | os.PathLike | None,
                   report: Callable[[Progress], None] | None, stop: Callable[[], bool] | None = None) -> int | None:
    """``proc.wait(timeout)``, calling ``report`` with each new progress report from ``path``
    meanwhile (and once more at the end).  Raises subprocess.TimeoutExpired like ``wait``.
    ``stop()``, asked every poll period, ends the wait early (returns None): a supervised process died."""
    end = time.monotonic() + timeout
    last: Progress | None = None

    def poll() -> None:
        nonlocal last
        if report is None or path is None:
            return
        p = read_progress(path)
        if p is not None and p != last:
            last = p
            report(p)

    while True:
        try:
            code = proc.wait(max(0.0, min(POLL_PERIOD_S, end - time.monotonic())))
        except subprocess.TimeoutExpired:
            poll()
            if stop is not None and stop():
                return None
            if time.monotonic() >= end:
                raise
            continue
        poll()
        return code


class ProgressPrinter:
    """Shows :class:`Progress` reports on ``stream`` (default stderr), prefixed by ``label``.

    A terminal gets one line rewritten in place, ended by :meth:`close`; anything else a line
    at most every :data:`LINE_PERIOD_S` seconds plus the final report.
    """

    def __init__(self, label: str = "", stream: TextIO | None = None, tty: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        if tty is None:
            try:
                tty = self.stream.isatty()
            except (AttributeError, ValueError):
                tty = False
        self.tty = tty
        self._width = 0
        self._last_line = -math.inf
        self._last: Progress | None = None
        self._printed_last = False

    def __call__(self, p: Progress) -> None:
        self._last = p
        line = (f"{self.label}: " if self.label else "") + p.text()
        if self.tty:
            pad = " " * max(0, self._width - len(line))
            self.stream.write("\r" + line + pad)
            self._width = len(line)
            self.stream.flush()
            return
        now = time.monotonic()
        if p.done or now - self._last_line >= LINE_PERIOD_S:
            self._last_line = now
            self.stream.write(line + "\n")
            self.stream.flush()
            self._printed_last = True
        else:
            self._printed_last = False

    def close(self) -> None:
        """End the run's progress: a terminal line gets its newline; elsewhere the last report is
        printed if it was not."""
        if self.tty:
            if self._width:
                self.stream.write("\n")
                self.stream.flush()
            self._width = 0
        elif self._last is not None and not self._printed_last:
            self.stream.write((f"{self.label}: " if self.label else "") + self._last.text() + "\n")
            self.stream.flush()
            self._printed_last = True

    def __enter__(self) -> "ProgressPrinter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def printer(enabled: bool, label: str = "", stream: TextIO | None = None) -> ProgressPrinter | None:
    """A :class:`ProgressPrinter`, or None when ``enabled`` is false (``--quiet``)."""
    return ProgressPrinter(label, stream) if enabled else None


@contextmanager
def showing(enabled: bool, label: str = "", stream: TextIO | None = None) -> Iterator[ProgressPrinter | None]:
    """``with showing(not args.quiet, name) as p: run_sil(..., progress=p)``: a printer (closed at
    the end, so a terminal line gets its newline) or None."""
    p = printer(enabled, label, stream)
    try:
        yield p
    finally:
        if p is not None:
            p.close()

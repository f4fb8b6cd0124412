"""What a sample's index means against the last one accepted: the stamp check at every boundary.

A discrete controller (or a plant taking commands) recovers the sample index
k from a message stamp (k = stamp / h).  One hostile or corrupted stamp must
neither latch the receiver onto a wrong timeline (a stamp 10 s ahead would
make every later, correct sample look old) nor reset it without cause.
:class:`SampleGuard` classifies each index:

* ``ACCEPT``: the next sample, or one up to ``max_gap`` periods ahead
  (samples lost on the way); ``samples`` is the number of periods since the
  last accepted one;
* ``DUPLICATE``: the same index again;
* ``JUMP`` / ``BACK``: implausibly far ahead, or behind: counted by the
  caller and skipped;
* ``RESYNC_AHEAD`` / ``RESYNC_BACK``: ``confirm`` consecutive samples agree
  on a new timeline (each one to ``max_gap`` periods after the previous):
  the stream really moved (a long outage, a restarted plant), so it is
  accepted from here; behind means a new run (the caller resets its law).

Pure Python, no ROS: the same object works in the nodes and in tests.
"""

from __future__ import annotations

from dataclasses import dataclass

ACCEPT = "accept"
DUPLICATE = "duplicate"
JUMP = "jump"
BACK = "back"
RESYNC_AHEAD = "resync_ahead"
RESYNC_BACK = "resync_back"

#: consecutive samples that must agree on a new timeline before it is taken
DEFAULT_CONFIRM = 10


@dataclass(frozen=True)
class Verdict:
    """Outcome of :meth:`SampleGuard.check`: ``kind`` (one of the module constants) and the
    periods since the last accepted sample (1 for a first sample or a resync)."""

    kind: str
    samples: int = 1

    @property
    def accepted(self) -> bool:
        return self.kind in (ACCEPT, RESYNC_AHEAD, RESYNC_BACK)


class SampleGuard:
    """Plausibility of sample indices (see module docstring).

    ``max_gap``: the most periods a sample may lie ahead of the last accepted
    one (>= 1); ``confirm``: consecutive agreeing samples that establish a
    new timeline (>= 1).
    """

    def __init__(self, max_gap: int, confirm: int = DEFAULT_CONFIRM) -> None:
        if max_gap < 1 or confirm < 1:
            raise ValueError(f"need max_gap >= 1 and confirm >= 1, got {max_gap}, {confirm}")
        self.max_gap, self.confirm = int(max_gap), int(confirm)
        self.reset()

    def reset(self) -> None:
        """Forget the timeline (the next sample is accepted as the first)."""
        self.last: int | None = None
        self._cand_last: int | None = None
        self._cand_count = 0
        self.jumps = 0          # samples skipped as implausibly far ahead
        self.backs = 0          # samples skipped as behind the timeline
        self.resyncs = 0        # new timelines taken

    def check(self, k: int) -> Verdict:
        """Classify index ``k`` and, if accepted, make it the last one."""
        last = self.last
        if last is None:
            self._take(k)
            return Verdict(ACCEPT)
        d = k - last
        if d == 0:
            return Verdict(DUPLICATE)
        if 0 < d <= self.max_gap:
            self._take(k)
            return Verdict(ACCEPT, d)
        # off the timeline: does it continue a candidate timeline?
        c = self._cand_last
        if c is not None and 0 < k - c <= self.max_gap:
            self._cand_count += 1
        else:
            self._cand_count = 1
        self._cand_last = k
        if self._cand_count >= self.confirm:
            self._take(k)
            self.resyncs += 1
            return Verdict(RESYNC_AHEAD if d > 0 else RESYNC_BACK)
        if d > 0:
            self.jumps += 1
            return Verdict(JUMP)
        self.backs += 1
        return Verdict(BACK)

    def _take(self, k: int) -> None:
        self.last = k
        self._cand_last = None
        self._cand_count = 0

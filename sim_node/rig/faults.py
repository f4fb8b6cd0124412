"""Fault models for message streams (issue: faults, bad input and load).

Pure logic, no ROS: decides for each incoming message whether it is dropped,
delayed and/or duplicated.  The relay node (:mod:`sim_node.rig.fault_relay`)
applies the decisions to a live topic.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field


@dataclass(frozen=True)
class LinkFaults:
    """Faults of one link.  drop/duplicate are probabilities per message, delay in s."""

    drop: float = 0.0
    delay: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0        # probability a message is truncated (undecodable bytes)

    def __post_init__(self) -> None:
        for name in ("drop", "duplicate", "corrupt"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} probability must be in [0, 1], got {v}")
        if self.delay < 0.0:
            raise ValueError(f"delay must be >= 0 s, got {self.delay}")


@dataclass
class FaultInjector:
    """Seeded per-message decisions; counts what it did."""

    faults: LinkFaults = field(default_factory=LinkFaults)
    seed: int = 0
    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    corrupted: int = 0

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def decide(self, now: float) -> list[float]:
        """Release times [s] for the copies of a message arriving at ``now`` (empty: dropped)."""
        self.received += 1
        f = self.faults
        if f.drop > 0.0 and self._rng.random() < f.drop:
            self.dropped += 1
            return []
        out = [now + f.delay]
        if f.duplicate > 0.0 and self._rng.random() < f.duplicate:
            self.duplicated += 1
            out.append(now + f.delay)
        return out

    def corrupts(self) -> bool:
        """Whether the next message is to be corrupted (drawn after :meth:`decide`)."""
        if self.faults.corrupt > 0.0 and self._rng.random() < self.faults.corrupt:
            self.corrupted += 1
            return True
        return False

    def counts(self) -> dict[str, int]:
        return {"received": self.received, "dropped": self.dropped, "duplicated": self.duplicated,
                "corrupted": self.corrupted}

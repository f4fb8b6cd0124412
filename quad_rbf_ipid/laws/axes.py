"""Helpers shared by the per-axis law banks."""

from __future__ import annotations

from typing import Sequence


def per_axis(v: Sequence[float] | float, n: int) -> list[float]:
    """A scalar broadcast to ``n`` axes, or a sequence of ``n`` values as floats."""
    if isinstance(v, (int, float)):
        return [float(v)] * n
    out = [float(x) for x in v]
    if len(out) != n:
        raise ValueError(f"expected {n} per-axis values, got {len(out)}")
    return out

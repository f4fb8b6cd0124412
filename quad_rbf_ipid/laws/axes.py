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


def second_difference(x: float, x1: float, x2: float, d_new: float, d_old: float) -> float:
    """Second derivative from samples x(t), x(t - d_new), x(t - d_new - d_old) on a non-uniform grid
    (d_new = d_old = h gives (x - 2 x1 + x2) / h², up to rounding)."""
    return 2.0 / (d_old + d_new) * ((x - x1) / d_new - (x1 - x2) / d_old)

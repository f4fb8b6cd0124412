"""Reverse saturation filter (Eq. 26): a dead zone that passes only large values.

    satrev(v) = v  if |v| > N  else 0
"""

from __future__ import annotations


def reverse_saturation(v: float, n: float) -> float:
    """Return ``v`` when ``|v| > n``, else 0 (``n`` >= 0 is the threshold N)."""
    return v if (v > n or v < -n) else 0.0

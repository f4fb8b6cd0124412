"""Generic classic Runge–Kutta 4 step (doc/equations.md §2: RK4 at h = 1 ms, ZOH inputs).

The plant's hot loop uses a fused copy of this scheme
(:meth:`sim_node.plant.dynamics.QuadrotorDynamics.step`); this plain version is the
reference it is tested against, and serves any other model.
"""

from __future__ import annotations

from typing import Callable, Sequence

Vector = Sequence[float]


def rk4_step(f: Callable[[float, Vector], Vector], t: float, x: Vector, h: float) -> tuple[float, ...]:
    """Advance ``x' = f(t, x)`` from ``t`` to ``t + h`` with one classic RK4 step."""
    k1 = f(t, x)
    k2 = f(t + h / 2, [a + h / 2 * b for a, b in zip(x, k1)])
    k3 = f(t + h / 2, [a + h / 2 * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    return tuple(a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))

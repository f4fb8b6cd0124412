"""The Lyapunov matrix of the error dynamics, as it enters the adaptation laws (Eqs. 27–28).

With the per-axis error state E = (e, e_dot), B = (0, 1)^T and the symmetric
P = [[P11, P12], [P12, P22]] (the paper: P = [[28.5, 0.5], [0.5, 28.5]]), the
RBF weight update (Eq. 27) and the robust gain update (Eq. 28) use

    E^T P B = P12 e + P22 e_dot

so only P12 and P22 matter.  The built-in I-PID family shares one P.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.interface import param


@dataclass(frozen=True)
class LyapunovParams:
    """P12 and P22 of P (ROS ``lyapunov.*``); declared once here."""

    p12: float = param(0.5, "P12 of the Lyapunov matrix in E^T P B (Eqs. 27-28)", lo=-1e6, hi=1e6)
    p22: float = param(28.5, "P22 of the Lyapunov matrix in E^T P B (Eqs. 27-28)", lo=-1e6, hi=1e6)


def etpb(params: LyapunovParams, e: Sequence[float], e_dot: Sequence[float]) -> list[float]:
    """E^T P B per axis: P12 e + P22 e_dot."""
    p12, p22 = params.p12, params.p22
    return [p12 * e[i] + p22 * e_dot[i] for i in range(len(e))]

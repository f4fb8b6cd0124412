"""Adaptive robust term (Eqs. 18–20, 28) with the reverse saturation filter (Eq. 26).

Per axis::

    s     = mu1 e + mu2 e_dot                                  (Eq. 18)
    eps   = rho s                                              (Eq. 19)
    eps_f = satrev(eps, N)   (or eps unfiltered, for the ablation)
    rho  += h kappa (E^T P B · s - beta rho)                   (Eq. 28)

eps is in the units of the I-PID bracket (m/s² on z, rad/s² on attitude).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis
from quad_rbf_ipid.laws.interface import PER_AXIS, param
from quad_rbf_ipid.laws.reverse_saturation import reverse_saturation

_AX = PER_AXIS


@dataclass(frozen=True)
class RobustParams:
    """The adaptive robust term's parameters (ROS ``robust.*``); declared once here."""

    mu1: tuple[float, ...] = param((0.5, 0.5, 0.5, 0.5), f"sliding variable gain on e, {_AX} (Eq. 18)",
                                   unit="1/s", lo=0.0, hi=1e6)
    mu2: tuple[float, ...] = param((0.2, 0.2, 0.2, 0.2), f"sliding variable gain on e_dot, {_AX} (Eq. 18)",
                                   unit="-", lo=0.0, hi=1e6)
    kappa: tuple[float, ...] = param((0.01, 0.01, 0.01, 0.01), f"rho adaptation rate kappa, {_AX} (Eq. 28)",
                                     lo=0.0, hi=1e6)
    beta: tuple[float, ...] = param((0.001, 0.001, 0.001, 0.001), f"rho leakage beta, {_AX} (Eq. 28)",
                                    lo=0.0, hi=1e6)
    threshold: tuple[float, ...] = param((0.1, 0.1, 0.1, 0.1), f"reverse-saturation threshold N, {_AX} (Eq. 26)",
                                         unit="m/s² on z, rad/s² on attitude", lo=0.0, hi=1e6)
    rho0: tuple[float, ...] = param((0.0, 0.0, 0.0, 0.0), f"initial rho, {_AX}", lo=-1e6, hi=1e6, live=False)


class AdaptiveRobustTerms:
    """One adaptive robust term per axis; :meth:`step` gives the term (Eqs. 18, 28) and adapts rho
    (Eqs. 19-20)."""

    def __init__(self, params: RobustParams | None = None, filtered: bool = True, n_axes: int = 4,
                 h: float = 0.001) -> None:
        self.n = n_axes
        self.h = h
        self.configure(params or RobustParams(), filtered)
        self.reset()

    def configure(self, params: RobustParams, filtered: bool) -> None:
        """Set gains (a field may be a scalar for every axis); rho is kept (``rho0`` applies at :meth:`reset`).
        ``filtered``: Eq. 26's reverse saturation on (False: the unfiltered ablation)."""
        n = self.n
        self.params = params
        self.mu1, self.mu2 = per_axis(params.mu1, n), per_axis(params.mu2, n)
        self.kappa, self.beta = per_axis(params.kappa, n), per_axis(params.beta, n)
        self.threshold, self.rho0 = per_axis(params.threshold, n), per_axis(params.rho0, n)
        self.filtered = bool(filtered)

    def reset(self) -> None:
        """rho back to rho0; outputs to zero."""
        self.rho = list(self.rho0)
        self.s = [0.0] * self.n
        self.eps = [0.0] * self.n
        self.eps_f = [0.0] * self.n

    def step(self, e: Sequence[float], e_dot: Sequence[float], epb: Sequence[float]) -> list[float]:
        """One sample on every axis: s, eps, eps_f with the current rho, then Eq. 28.

        Returns eps_f per axis (eps itself when unfiltered), computed from rho
        *before* this step's update (doc/equations.md §8); ``epb`` is E^T P B per axis.
        """
        h = self.h
        n_ = self.n
        s = [0.0] * n_
        eps = [0.0] * n_
        ef = [0.0] * n_
        rho = self.rho
        filtered = self.filtered
        for i in range(n_):
            si = self.mu1[i] * e[i] + self.mu2[i] * e_dot[i]
            r = rho[i]
            v = r * si
            s[i] = si
            eps[i] = v
            ef[i] = reverse_saturation(v, self.threshold[i]) if filtered else v
            rho[i] = r + h * self.kappa[i] * (epb[i] * si - self.beta[i] * r)
        self.s, self.eps, self.eps_f = s, eps, ef
        return ef

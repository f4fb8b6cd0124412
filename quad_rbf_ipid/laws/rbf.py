"""RBF network compensators: one 2-5-1 network per axis (Eqs. 11–12, 27).

Each axis' network takes its error pair (e, e_dot); hidden units are
Gaussians whose centres ``c_j`` are used for both inputs (optionally scaled
per axis by ``center_scale``)::

    H_j = exp(-((e - c_j)² + (e_dot - c_j)²) / (2 b_w²))        (Eq. 11)
    dH  = W^T H                                                (Eq. 12)
    W  += h gamma (E^T P B · H - sigma W)                       (Eq. 27)

``E^T P B = P12 e + P22 e_dot`` is computed by the caller.  dH is in the
units of the I-PID bracket (m/s² on z, rad/s² on attitude).  The class holds
all axes' networks side by side (independent, no shared weights): a single
call per step instead of one per axis keeps the 1 kHz loop cheap in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quad_rbf_ipid.laws.axes import per_axis
from quad_rbf_ipid.laws.interface import PER_AXIS, param

_AX = PER_AXIS


@dataclass(frozen=True)
class RBFParams:
    """The RBF networks' parameters (ROS ``rbf.*``); declared once here.  ``w0`` has one weight per centre."""

    centers: tuple[float, ...] = param((-1.0, -0.5, 0.0, 0.5, 1.0), "RBF centres c_j, used for both inputs "
                                       "(Eq. 11)", lo=-1e3, hi=1e3, live=False, any_length=True)
    center_scale: tuple[float, ...] = param((1.0, 1.0, 1.0, 1.0), f"scale of the centres, {_AX}", lo=1e-6, hi=1e3)
    width: tuple[float, ...] = param((15.0, 15.0, 15.0, 15.0), f"Gaussian width b_w, {_AX} (Eq. 11)",
                                     lo=1e-6, hi=1e6)
    w0: tuple[float, ...] = param((0.1, 0.01, 0.1, 0.01, 0.1), "initial RBF weights W(0), one per centre",
                                  lo=-1e3, hi=1e3, live=False, any_length=True)
    gamma: tuple[float, ...] = param((0.7, 0.7, 0.7, 0.7), f"weight adaptation rate gamma, {_AX} (Eq. 27)",
                                     lo=0.0, hi=1e6)
    sigma: tuple[float, ...] = param((0.2, 0.2, 0.2, 0.2), f"weight leakage sigma, {_AX} (Eq. 27)", lo=0.0, hi=1e6)

    def __post_init__(self) -> None:
        if len(self.w0) != len(self.centers):
            raise ValueError(f"w0: expected one weight per centre ({len(self.centers)}), got {len(self.w0)}")


class RBFNetworks:
    """Independent RBF networks, one per axis; :meth:`step` gives dH (Eqs. 11-12) and adapts W (Eq. 27)."""

    def __init__(self, params: RBFParams | None = None, n_axes: int = 4, h: float = 0.001) -> None:
        self.n = n_axes
        self.h = h
        self.configure(params or RBFParams())
        self.reset()

    def configure(self, params: RBFParams) -> None:
        """Set the design and adaptation gains (a per-axis field may be a scalar for every axis); weights are
        kept (see :meth:`reset`)."""
        n = self.n
        centers, w0 = params.centers, params.w0
        if hasattr(self, "W") and len(centers) != len(self.W[0]):
            raise ValueError("the number of centres cannot change without a reset")
        width, gamma, sigma = per_axis(params.width, n), per_axis(params.gamma, n), per_axis(params.sigma, n)
        scale = per_axis(params.center_scale, n)
        self.params = params
        self.base_centers = tuple(float(c) for c in centers)
        #: centres per axis (base centres times the axis' scale)
        self.centers = [tuple(c * scale[i] for c in self.base_centers) for i in range(n)]
        self.width = width
        self._k = [-0.5 / (b * b) for b in width]
        self.w0 = tuple(float(w) for w in w0)
        self.gamma, self.sigma = gamma, sigma

    def reset(self) -> None:
        """Weights back to ``w0``; activations and outputs to zero."""
        m = len(self.w0)
        self.W = [list(self.w0) for _ in range(self.n)]
        self.H = [[0.0] * m for _ in range(self.n)]
        self.dH = [0.0] * self.n

    def step(self, e: Sequence[float], e_dot: Sequence[float], epb: Sequence[float]) -> list[float]:
        """One sample on every axis: Eqs. 11–12 with the current weights, then Eq. 27.

        Returns dH per axis, computed from the weights *before* this step's
        update (doc/equations.md §8); ``epb`` is E^T P B per axis.  Activations are kept
        in ``H``, outputs in ``dH``, weights in ``W``.
        """
        exp = math.exp
        h = self.h
        dH = []
        Hs = []
        for i in range(self.n):
            ei, di, k, q = e[i], e_dot[i], self._k[i], epb[i]
            hg = h * self.gamma[i]
            sg = self.sigma[i]
            H = []
            Wn = []
            acc = 0.0
            for c, w in zip(self.centers[i], self.W[i]):
                a = ei - c
                b = di - c
                g = exp(k * (a * a + b * b))
                H.append(g)
                acc += w * g
                Wn.append(w + hg * (q * g - sg * w))
            self.W[i] = Wn
            Hs.append(H)
            dH.append(acc)
        self.H, self.dH = Hs, dH
        return dH

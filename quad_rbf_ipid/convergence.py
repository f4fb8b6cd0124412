"""Convergence, overshoot and settling of one error series (the paper's Sec. 4.2 wording).

The paper (Kim & Suh 2024, Sec. 4.2) says an axis "converges at" a time and
gives a "max error"; it does not define either.  This module fixes one
definition of each, used for every controller, profile, headless run and bag:

* **converged at** ``t_c``: the first sample time after which ``|e| <= band``
  holds for every remaining sample of the run.  ``0`` (the first sample's time)
  if the error never leaves the band; ``None`` if the last sample is outside it
  (never converged).  A late excursion out of the band moves ``t_c`` past it.
  With ``min_hold_s`` (:func:`convergence`), an axis that enters the band for
  good less than that long before the end of the run counts as not converged
  (a run that drifts into the band in its last samples shows no convergence).
* **max error after convergence**: ``max |e(t)|`` over ``t >= t_c`` (at most
  ``band`` by construction: it says how far inside the band the axis stays).
  For an axis that never converges, the same maximum over ``t >= 3 s`` (the
  paper's "within 3 s" horizon, doc/equations.md §15's after-3-s window) is reported
  instead and flagged.
* **overshoot** of a step response ``y`` from ``y0`` to ``r``: the largest
  excursion beyond ``r`` in the direction of the step, in percent of the
  step size ``|r - y0|`` (0 when ``y`` never passes ``r``).
* **settling time** of a step: ``converged at`` of ``r - y`` with the band a
  fraction of the step size (2 %, the usual control-engineering criterion).

Errors are reference minus actual (doc/equations.md §15).  Times in seconds, errors in the
axis' unit (m or rad).  Pure numpy; no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the paper's "within 3 s" horizon [s] (also doc/equations.md §15's after-3-s window)
HORIZON_S = 3.0
#: settling band as a fraction of the step size (2 % criterion)
SETTLE_FRACTION = 0.02


def converged_at(t: np.ndarray, e: np.ndarray, band: float) -> float | None:
    """First time ``t_c`` [s] with ``|e| <= band`` at every sample from ``t_c`` to the end; None if never.

    ``t`` and ``e`` are equally long 1-D arrays (sample times [s], errors); NaN counts as outside.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(e, dtype=float))
    if t.shape != a.shape or t.ndim != 1:
        raise ValueError(f"t and e must be 1-D arrays of one length, got {t.shape} and {a.shape}")
    if band < 0 or not np.isfinite(band):
        raise ValueError(f"band must be a finite number >= 0, got {band!r}")
    if a.size == 0:
        return None
    outside = np.nonzero(~(a <= band))[0]         # NaN is outside
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == a.size - 1:
        return None
    return float(t[outside[-1] + 1])


def max_abs_from(t: np.ndarray, e: np.ndarray, t0: float) -> float | None:
    """``max |e|`` over the samples with ``t >= t0`` (a rounding margin keeps ``t0`` itself in); None if none."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(e, dtype=float))
    sel = t >= t0 - 1e-9 * max(1.0, abs(t0))
    return float(a[sel].max()) if sel.any() else None


def overshoot_pct(y: np.ndarray, y0: float, r: float) -> float | None:
    """Overshoot [%] of the step response ``y`` from ``y0`` to ``r``: ``max((y - r) sign(r - y0)) / |r - y0|``,
    at least 0; None for a zero step."""
    step = float(r) - float(y0)
    if step == 0.0 or np.asarray(y).size == 0:
        return None
    beyond = (np.asarray(y, dtype=float) - r) * np.sign(step)
    return float(max(0.0, np.nanmax(beyond)) / abs(step) * 100.0)


def settling_time(t: np.ndarray, y: np.ndarray, y0: float, r: float,
                  fraction: float = SETTLE_FRACTION, min_hold_s: float = 0.0) -> float | None:
    """Settling time [s] of a step from ``y0`` to ``r``: :func:`converged_at` of ``r - y`` with band
    ``fraction * |r - y0|``; None if it never settles, settles less than ``min_hold_s`` before the
    last sample, or the step is zero."""
    step = abs(float(r) - float(y0))
    if step == 0.0:
        return None
    tc = converged_at(t, float(r) - np.asarray(y, dtype=float), fraction * step)
    if tc is not None and min_hold_s > 0 and tc > float(np.asarray(t)[-1]) - min_hold_s:
        return None
    return tc


@dataclass(frozen=True)
class Convergence:
    """One axis: when it converged (None: never), the band [axis unit], and the max error after it."""

    band: float
    converged_at: float | None
    max_error: float | None          # after convergence; after HORIZON_S when never converged
    max_error_from: float | None     # the time [s] max_error is taken from (t_c, or HORIZON_S)
    max_error_run: float | None      # max |e| over the whole run (for information)

    @property
    def converged(self) -> bool:
        return self.converged_at is not None


def convergence(t: np.ndarray, e: np.ndarray, band: float, horizon_s: float = HORIZON_S,
                min_hold_s: float = 0.0) -> Convergence:
    """:class:`Convergence` of an error series (see the module docstring); ``min_hold_s`` [s]: how long
    before the last sample ``t_c`` must be for the axis to count as converged."""
    tc = converged_at(t, e, band)
    if tc is not None and min_hold_s > 0 and tc > float(np.asarray(t)[-1]) - min_hold_s:
        tc = None
    t_from = tc if tc is not None else horizon_s
    a = np.abs(np.asarray(e, dtype=float))
    return Convergence(band=float(band), converged_at=tc, max_error=max_abs_from(t, e, t_from),
                       max_error_from=t_from if a.size else None,
                       max_error_run=float(np.nanmax(a)) if a.size else None)

"""Tracking metrics (doc/equations.md §15, with the exact definitions), from recorded arrays.

The same function serves a live run, a headless run and a bag read back, so
a replayed bag reproduces the table.  Errors are reference minus actual
(phi and theta against phi_d, theta_d); no angle wrapping.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from quad_rbf_ipid import METRIC_AXES

TOLERANCE = 0.05        # |e| band for settling_time and first_reach
AFTER_S = 3.0           # start of the "after 3 s" windows (inclusive)
INPUTS = ("U_z", "U_phi", "U_theta", "U_psi")


def after_window(t: np.ndarray) -> np.ndarray:
    """Samples of the "after 3 s" windows (t >= AFTER_S, with a rounding margin so 3.000 s is in)."""
    return t >= AFTER_S - 1e-9 * max(1.0, AFTER_S)


def axis_metrics(t: np.ndarray, e: np.ndarray, tol: float = TOLERANCE) -> dict[str, float | None]:
    """RMSE, RMSE and max |e| after 3 s, settling time and first reach of one axis."""
    a = np.abs(e)
    after = after_window(t)
    out: dict[str, float | None] = {
        "rmse": float(np.sqrt(np.mean(e * e))) if e.size else None,
        "rmse_after_3s": float(np.sqrt(np.mean(e[after] ** 2))) if after.any() else None,
        "max_abs_after_3s": float(a[after].max()) if after.any() else None,
    }
    outside = np.nonzero(a >= tol)[0]
    if outside.size == 0:
        settling: float | None = 0.0
    elif outside[-1] == a.size - 1:
        settling = None
    else:
        settling = float(t[outside[-1] + 1])
    out["settling_time"] = settling
    inside = np.nonzero(a < tol)[0]
    out["first_reach"] = float(t[inside[0]]) if inside.size else None
    return out


def compute_metrics(
    t: Sequence[float],
    actual: Mapping[str, Sequence[float]],
    reference: Mapping[str, Sequence[float]],
    u: np.ndarray | None = None,
    *,
    h: float | None = None,
    controller: str = "",
    profile: str = "",
    duration_s: float | None = None,
    diverged: bool = False,
    divergence: str | None = None,
) -> dict[str, Any]:
    """doc/equations.md §15 ``metrics.json`` dict from time, actual and reference series per axis, and U (N×4)."""
    t = np.asarray(t, dtype=float)
    if h is None:
        h = float(t[1] - t[0]) if t.size > 1 else 0.001
    axes = {}
    for ax in METRIC_AXES:
        e = np.asarray(reference[ax], dtype=float) - np.asarray(actual[ax], dtype=float)
        axes[ax] = axis_metrics(t, e)
    psi = np.asarray(actual["psi"], dtype=float)
    psi_r = float(np.asarray(reference["psi"], dtype=float)[-1]) if t.size else 1.0
    scale = abs(psi_r) if psi_r != 0.0 else 1.0
    out: dict[str, Any] = {
        "controller": controller,
        "profile": profile,
        "duration_s": float(duration_s) if duration_s is not None else float(t.size * h),
        "steps": int(t.size),
        "axes": axes,
        "psi_overshoot_pct": float((psi.max() - psi_r) / scale * 100.0) if t.size else None,
        "diverged": bool(diverged),
    }
    if divergence:
        out["divergence"] = divergence
    if u is not None and len(u):
        u = np.asarray(u, dtype=float)
        after = after_window(t)
        du = np.abs(np.diff(u, axis=0))
        idx = np.nonzero(after[1:])[0]
        out["control_effort"] = {n: float(np.sum(np.abs(u[:, i])) * h) for i, n in enumerate(INPUTS)}
        out["chattering"] = {n: (float(du[idx, i].mean()) if idx.size else None) for i, n in enumerate(INPUTS)}
    return out


def _fmt(v: Any, width: int = 9) -> str:
    if v is None:
        return "-".rjust(width)
    if isinstance(v, float) and (abs(v) >= 1e4 or (v != 0 and abs(v) < 1e-3)):
        return f"{v:{width}.2e}"
    return f"{v:{width}.4f}"


def format_table(m: Mapping[str, Any]) -> str:
    """Plain-text doc/equations.md §15 table of one run."""
    cols = ("rmse", "rmse_after_3s", "max_abs_after_3s", "settling_time", "first_reach")
    head = (f"{m.get('controller', '')} / {m.get('profile', '')}: {m.get('steps', 0)} steps, "
            f"{m.get('duration_s', 0):g} s")
    if m.get("diverged"):
        head += f"  DIVERGED: {m.get('divergence', '')}"
    lines = [head, "axis   " + " ".join(c.rjust(16) for c in cols)]
    for ax in METRIC_AXES:
        a = m["axes"][ax]
        lines.append(f"{ax:<6} " + " ".join(_fmt(a[c], 16) for c in cols))
    po = m.get("psi_overshoot_pct")
    lines.append(f"psi overshoot: {'-' if po is None else f'{po:.2f} %'}")
    if "control_effort" in m:
        lines.append("control effort ∫|U|dt: " + ", ".join(f"{k} {v:.4g}" for k, v in m["control_effort"].items()))
        lines.append("chattering mean|ΔU| after 3 s: " + ", ".join(
            f"{k} {'-' if v is None else f'{v:.3g}'}" for k, v in m["chattering"].items()))
    return "\n".join(lines)


def format_comparison(a: Mapping[str, Any], b: Mapping[str, Any], metric: str = "rmse") -> str:
    """Per-axis table of two runs with the ratio a/b (below 1: a is better)."""
    na, nb = a.get("controller", "a"), b.get("controller", "b")
    lines = [f"{metric}: {na} vs {nb} (profile {a.get('profile', '')})",
             f"{'axis':<6} {na:>16} {nb:>16} {'ratio':>9}  better"]
    for ax in METRIC_AXES:
        va, vb = a["axes"][ax][metric], b["axes"][ax][metric]
        ratio = (va / vb) if (va is not None and vb not in (None, 0.0)) else None
        better = "-" if ratio is None else (na if ratio < 1.0 else nb)
        lines.append(f"{ax:<6} {_fmt(va, 16)} {_fmt(vb, 16)} {_fmt(ratio, 9)}  {better}")
    for m, n in ((a, na), (b, nb)):
        if m.get("diverged"):
            lines.append(f"{n} DIVERGED: {m.get('divergence', '')}")
    return "\n".join(lines)

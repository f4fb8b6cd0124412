"""``quadsil report``: doc/equations.md §15 metrics and the paper's figures, from bags only.

:func:`make_report` reads one bag (or several, to compare, e.g. proposed vs PID)
with :func:`sim_node.bag.reader.read_run`, computes the metrics with the same
function as the live run (:func:`sim_node.experiments.runner.metrics_from_series`), and
writes into ``out``::

    metrics.json      one bag: the run's metrics (same schema as quadsil sim);
                      several: {label: metrics, ...} in the order given
    report.md         tables (format_table; two runs: format_comparison; more:
                      sim_node.experiments.compare.format_rankings), run facts,
                      parameter changes, the figures below embedded, and the
                      paper's Sec. 4.2 claims measured on the bags
                      (sim_node.experiments.claims)
    trajectory_3d.png     3D trajectory vs reference (paper Fig. 4)
    position.png          x, y, z tracking and errors (Figs. 5-7)
    attitude.png          phi vs phi_d, theta vs theta_d, psi vs psi_r, errors (Figs. 8-10)
    inputs.png            U_z, U_phi, U_theta, U_psi (Fig. 11)
    internals.png         dH, eps, eps_f, rho per controlled axis (the I-PID family)
    rbf_weights.png       RBF weights W per axis (the I-PID family)
    law_signals.png       any other law's declared signals per axis (quad_rbf_ipid.laws.interface)

With several bags every figure overlays all runs (reference drawn once), each
run in its own colour (:data:`STYLES`, by position), the same in every figure.
Errors are reference minus actual, as in the metrics.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from quad_rbf_ipid import CONTROL_AXES
from quad_rbf_ipid.metrics import format_comparison, format_table
from sim_node.experiments.series import ADAPTATION_KEYS

FIGURES = ("trajectory_3d", "position", "attitude", "inputs", "internals", "rbf_weights")
#: figures made only when a run has the signals (a plug-in law's declared signals)
OPTIONAL_FIGURES = ("law_signals",)
#: series every run has, or the built-in variants' signals (plotted by their own figures)
STANDARD_SERIES = ("t", "state", "ref", "x_d", "x_d_dot", "x_d_dd", "u", "u_raw", "e", "e_dot", "rotor_speeds",
                   "command_k", "dH", "eps", "eps_f", "rho", "W")
#: one style per run, by position: the same law keeps its colour in every figure (the first two are the
#: historical proposed-vs-pid pair; then tab10's other colours, line styles cycling)
STYLES = ({"color": "tab:blue", "ls": "-"}, {"color": "tab:red", "ls": "--"}) + tuple(
    {"color": c, "ls": ls} for c, ls in zip(
        ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray"),
        ("-.", ":", "-", "--", "-.", ":", "-", "--")))
MAX_RUNS = len(STYLES)
REF_STYLE = {"color": "black", "ls": ":", "lw": 1.2}


@dataclass
class Report:
    out: Path
    labels: list[str]
    metrics: list[dict[str, Any]]
    figures: list[Path] = field(default_factory=list)
    text: str = ""
    notes: list[str] = field(default_factory=list)     # e.g. "BAG: recovered by bag-recover: ..."


def _labels(runs, labels: Sequence[str] | None) -> list[str]:
    if labels:
        return list(labels)
    out = [r.controller or r.bag.name for r in runs]
    if len(set(out)) < len(out):         # the same law twice: name the runs by their folders
        out = [f"{o} ({r.bag.parent.name}/{r.bag.name})" for o, r in zip(out, runs)]
    return out


def make_report(bags: Sequence[str | Path], out: str | Path, *, labels: Sequence[str] | None = None,
                plots: bool = True, claims_profiles: Sequence[str] | bool = False) -> Report:
    """Metrics + plots of one bag, or of several compared (at most :data:`MAX_RUNS`).  Returns what was
    written.

    report.md always gets the paper's Sec. 4.2 claims measured on the bag(s) (sim_node.experiments.claims);
    ``claims_profiles`` (True: every committed profile, or a list of names) adds the claims table of
    headless runs of those profiles, also written to claims.json."""
    from sim_node.bag.reader import read_run

    if not 1 <= len(bags) <= MAX_RUNS:
        raise ValueError(f"report takes one bag, or up to {MAX_RUNS} to compare")
    if labels is not None and len(labels) != len(bags):
        raise ValueError(f"{len(labels)} labels for {len(bags)} bags")
    runs = [read_run(b) for b in bags]
    names = _labels(runs, labels)
    if len(set(names)) < len(names):
        raise ValueError(f"two runs share a label ({', '.join(names)}); give --labels")
    metrics = [r.metrics() for r in runs]
    for r, m in zip(runs, metrics):
        if r.partial:          # a repaired or lossy bag: the numbers are of what it kept, and say so
            m["partial"] = r.partial
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if len(runs) == 1:
        doc: Any = metrics[0]
    else:
        doc = dict(zip(names, metrics))
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    rep = Report(out=out, labels=names, metrics=metrics,
                 notes=[f"{r.bag}: {r.partial}" for r in runs if r.partial])
    if plots:
        rep.figures = plot_runs(runs, names, out)
    rep.text = _markdown(runs, names, metrics, rep.figures) + _claims_markdown(runs, names, claims_profiles, out)
    (out / "report.md").write_text(rep.text)
    return rep


def _claims_markdown(runs, names, claims_profiles, out: Path) -> str:
    """report.md's section "The paper's claims (Sec. 4.2)": measured on the bags; with
    ``claims_profiles``, the side-by-side table of the profiles too (and claims.json)."""
    from sim_node.experiments.claims import all_claims, claims_for_runs, claims_markdown, definitions_markdown

    lines = ["", "## The paper's claims (Sec. 4.2)", "", "Measured on the bag(s) above, next to the paper's figure for "
             "the law it ran (the proposed controller's for an I-PID variant).", "", definitions_markdown(), "",
             claims_for_runs(names, runs), ""]
    if claims_profiles:
        pcs = all_claims(None if claims_profiles is True else list(claims_profiles))
        (out / "claims.json").write_text(json.dumps([pc.to_dict() for pc in pcs], indent=2) + "\n")
        lines += ["### Side by side: headless runs of the committed profiles (`quadsil claims`)", "",
                  claims_markdown(pcs, definitions=False), ""]
    return "\n".join(lines)


def tables(metrics: Sequence[dict[str, Any]], labels: Sequence[str] | None = None) -> str:
    """The text printed by ``quadsil report``: the table(s) and, for two runs, the ratio comparisons;
    for more, one table per metric with the best per axis marked (sim_node.experiments.compare)."""
    parts = [(f"PARTIAL DATA: {m['partial']}\n" if m.get("partial") else "") + format_table(m) for m in metrics]
    if len(metrics) == 2:
        parts.append(format_comparison(metrics[0], metrics[1], "rmse"))
        parts.append(format_comparison(metrics[0], metrics[1], "rmse_after_3s"))
    elif len(metrics) > 2:
        from sim_node.experiments.compare import format_rankings

        parts.append(format_rankings(metrics, labels))
    return "\n\n".join(parts)


def _markdown(runs, names, metrics, figures: Sequence[Path]) -> str:
    title = " vs ".join(names)
    lines = [f"# Run report: {title}", ""]
    for name, r in zip(names, runs):
        lines += [f"## {name}", "",
                  f"* bag: `{r.bag}`",
                  f"* controller: `{r.controller or '-'}`, profile: `{r.profile or '-'}`",
                  f"* steps: {r.steps} (h = {r.h:g} s, {r.steps * r.h:g} s of sim time)"
                  + (f", missing steps: {len(r.missing_steps)}" if r.missing_steps else ""),
                  "* messages: " + ", ".join(f"`{k}` {v}" for k, v in r.counts.items()), ""]
        if r.partial:
            lines += [f"**Partial data:** {r.partial}.", ""]
        if r.diverged:
            lines += [f"**Diverged:** {r.divergence}", ""]
        changes = [c for c in r.config.get("changes", []) if c["kind"] != "new"]
        if changes:
            lines += ["Parameter changes during the run:", "", "| t [s] | node | parameter | value |",
                      "|---:|---|---|---|"]
            lines += [f"| {c['t']:.3f} | `{c['node']}` | `{c['name']}` | `{c['value']}` |" for c in changes]
            lines.append("")
    lines += ["## Metrics (doc/equations.md §15)", "", "```", tables(metrics, names if len(metrics) > 2 else None),
              "```", ""]
    if figures:
        lines += ["## Figures", ""]
        captions = {
            "trajectory_3d": "3D trajectory vs reference (paper Fig. 4)",
            "position": "Position tracking and errors (Figs. 5-7)",
            "attitude": "Attitude tracking and errors (Figs. 8-10)",
            "inputs": "Control inputs (Fig. 11)",
            "internals": "RBF output dH, robust term eps, filtered eps_f, adaptive rho",
            "rbf_weights": "RBF weights W",
            "law_signals": "The law's declared internal signals",
        }
        for f in figures:
            lines += [f"### {captions.get(f.stem, f.stem)}", "", f"![{f.stem}]({f.name})", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- plots
MAX_POINTS = 5000      # per plotted line (every k-th sample; the metrics use all of them)


class _Thin:
    """A run with its series thinned to at most MAX_POINTS samples, for plotting."""

    def __init__(self, run) -> None:
        n = run.steps
        k = max(1, -(-n // MAX_POINTS))
        self.series = {key: v[::k] for key, v in run.series.items()}
        self.steps = len(self.series["t"])


def plot_runs(runs, names: Sequence[str], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    runs = [_Thin(r) for r in runs]
    made = []
    for fn in (_fig_3d, _fig_position, _fig_attitude, _fig_inputs, _fig_internals, _fig_weights, _fig_law_signals):
        fig, stem = fn(plt, runs, names)
        if fig is None:
            continue
        path = out / f"{stem}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        made.append(path)
    return made


def _longest(runs):
    return max(runs, key=lambda r: r.steps)


def _prefix_equal(a: np.ndarray, b: np.ndarray) -> bool:
    n = min(len(a), len(b))
    return bool(np.array_equal(a[:n], b[:n], equal_nan=True))


def _legend(ax) -> None:
    h, l = ax.get_legend_handles_labels()
    if h:
        ax.legend(fontsize=7, loc="upper right")


def _fig_3d(plt, runs, names):
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(111, projection="3d")
    r0 = _longest(runs).series
    ax.plot(r0["ref"][:, 0], r0["ref"][:, 1], r0["ref"][:, 2], label="reference", **REF_STYLE)
    for run, name, st in zip(runs, names, STYLES):
        s = run.series["state"]
        ax.plot(s[:, 0], s[:, 1], s[:, 2], label=name, lw=1.0, **st)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("3D trajectory")
    _legend(ax)
    fig.tight_layout()
    return fig, "trajectory_3d"


def _tracking(plt, runs, names, rows, title, stem):
    """rows: (label, unit, actual(series) -> array, reference(series) -> array)."""
    fig, axes = plt.subplots(len(rows), 2, figsize=(11, 2.4 * len(rows)), sharex=True, squeeze=False)
    for i, (lab, unit, act, ref) in enumerate(rows):
        a_tr, a_er = axes[i]
        s0 = _longest(runs).series
        a_tr.plot(s0["t"], ref(s0), label=f"{lab} reference", **REF_STYLE)
        for run, name, st in zip(runs, names, STYLES):
            s = run.series
            a_tr.plot(s["t"], act(s), label=name, lw=1.0, **st)
            a_er.plot(s["t"], ref(s) - act(s), label=name, lw=1.0, **st)
            if len(runs) > 1 and not _prefix_equal(ref(s), ref(s0)):
                a_tr.plot(s["t"], ref(s), lw=0.8, color=st["color"], ls=":", label=f"{lab} ref ({name})")
        a_tr.set_ylabel(f"{lab} [{unit}]")
        a_er.set_ylabel(f"e_{lab} [{unit}]")
        a_er.axhline(0.0, color="grey", lw=0.5)
        _legend(a_tr)
        _legend(a_er)
    axes[-1][0].set_xlabel("t [s]")
    axes[-1][1].set_xlabel("t [s]")
    axes[0][0].set_title(f"{title}: tracking")
    axes[0][1].set_title(f"{title}: error (reference - actual)")
    fig.tight_layout()
    return fig, stem


def _fig_position(plt, runs, names):
    rows = [(ax, "m", (lambda s, i=i: s["state"][:, i]), (lambda s, i=i: s["ref"][:, i]))
            for i, ax in enumerate(("x", "y", "z"))]
    return _tracking(plt, runs, names, rows, "Position", "position")


def _fig_attitude(plt, runs, names):
    rows = [
        ("phi", "rad", lambda s: s["state"][:, 3], lambda s: s["x_d"][:, 1]),
        ("theta", "rad", lambda s: s["state"][:, 4], lambda s: s["x_d"][:, 2]),
        ("psi", "rad", lambda s: s["state"][:, 5], lambda s: s["ref"][:, 9]),
    ]
    return _tracking(plt, runs, names, rows, "Attitude", "attitude")


def _fig_inputs(plt, runs, names):
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    units = ("N", "N·m", "N·m", "N·m")
    for i, (ax, lab) in enumerate(zip(axes, ("U_z", "U_phi", "U_theta", "U_psi"))):
        for run, name, st in zip(runs, names, STYLES):
            s = run.series
            ax.plot(s["t"], s["u"][:, i], label=name, lw=0.8, **st)
        ax.set_ylabel(f"{lab} [{units[i]}]")
        _legend(ax)
    axes[0].set_title("Control inputs (applied, after saturation)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig, "inputs"


def _fig_internals(plt, runs, names):
    keys = ADAPTATION_KEYS
    if not all(k in runs[0].series and np.isfinite(runs[0].series[k]).any() for k in keys):
        return None, "internals"            # another law: no RBF or robust term
    fig, axes = plt.subplots(4, 4, figsize=(13, 9), sharex=True)
    for j, k in enumerate(keys):
        for i, a in enumerate(CONTROL_AXES):
            ax = axes[i][j]
            for run, name, st in zip(runs, names, STYLES):
                s = run.series
                ax.plot(s["t"], s[k][:, i], label=name, lw=0.8, **st)
            if i == 0:
                ax.set_title(k)
            if j == 0:
                ax.set_ylabel(a)
            if i == 0 and j == 0:
                _legend(ax)
    for j in range(4):
        axes[-1][j].set_xlabel("t [s]")
    fig.suptitle("RBF output and robust term")
    fig.tight_layout()
    return fig, "internals"


def _fig_weights(plt, runs, names):
    W0 = runs[0].series.get("W")
    if W0 is None or W0.ndim != 3 or W0.shape[2] == 0 or not np.isfinite(W0).any():
        return None, "rbf_weights"
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for i, a in enumerate(CONTROL_AXES):
        ax = axes[i]
        for run, name, st in zip(runs, names, STYLES):
            s = run.series
            W = s["W"]
            for j in range(W.shape[2]):
                ax.plot(s["t"], W[:, i, j], lw=0.8, color=st["color"], ls=st["ls"],
                        alpha=0.4 + 0.6 * (j + 1) / W.shape[2], label=f"{name} W{j}" if len(runs) == 1 else
                        (name if j == 0 else None))
        ax.set_ylabel(f"W ({a})")
        _legend(ax)
    axes[0].set_title("RBF weights")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig, "rbf_weights"


def _fig_law_signals(plt, runs, names):
    """Per-axis signals a plug-in law declared (series N x 4 not among :data:`STANDARD_SERIES`)."""
    keys = []
    for run in runs:
        for k, v in run.series.items():
            if (k not in STANDARD_SERIES and k not in keys and getattr(v, "ndim", 0) == 2 and v.shape[1] == 4
                    and np.isfinite(v).any()):
                keys.append(k)
    if not keys:
        return None, "law_signals"
    keys = keys[:6]
    fig, axes = plt.subplots(4, len(keys), figsize=(3.3 * len(keys) + 1.5, 9), sharex=True, squeeze=False)
    for j, k in enumerate(keys):
        for i, a in enumerate(CONTROL_AXES):
            ax = axes[i][j]
            for run, name, st in zip(runs, names, STYLES):
                s = run.series
                if k in s:
                    ax.plot(s["t"], s[k][:, i], label=name, lw=0.8, **st)
            if i == 0:
                ax.set_title(k)
            if j == 0:
                ax.set_ylabel(a)
            if i == 0 and j == 0:
                _legend(ax)
    for j in range(len(keys)):
        axes[-1][j].set_xlabel("t [s]")
    fig.suptitle("Law signals")
    fig.tight_layout()
    return fig, "law_signals"

"""N-way comparisons: which laws to run, and one table per metric with the best marked.

Laws are named the way ``--controller`` names them.  Every name a comparison
takes goes through :func:`resolve_law` -- the one place that knows which
laws exist (today the five built-in variants, doc/equations.md §8–7; registered laws
slot in here) -- and :func:`parse_laws` for a comma-separated list.

:func:`format_ranking` prints one metric over any number of runs: a column
per law, the best value per axis marked ``*`` (lowest; for every doc/equations.md §15
metric lower is better; ``-`` (none: never settled, no window) never wins),
and a last column naming the best law.  Two runs keep their historical
ratio table (:func:`quad_rbf_ipid.metrics.format_comparison`); the commands
choose.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid.metrics import _fmt

#: the comparison a bare ``--compare`` runs (the paper's: the proposed controller against its PID)
DEFAULT_COMPARE = ("proposed", "pid")
#: metrics that get a table in an N-way comparison (doc/equations.md §15; lower is better for each)
RANK_METRICS = ("rmse", "rmse_after_3s", "max_abs_after_3s", "settling_time")


def known_laws() -> tuple[str, ...]:
    """Registered law names, in a stable order (the built-in variants first; quad_rbf_ipid.laws.registry)."""
    from quad_rbf_ipid.laws import registry

    return registry.names()


def resolve_law(name: str) -> str:
    """The canonical name of the law ``name`` (surrounding space ignored): a registered name or an
    importable ``module:Class``; ValueError naming the known laws for anything else."""
    from quad_rbf_ipid.laws import registry

    n = name.strip()
    if n in known_laws():
        return n
    if ":" in n:
        try:
            registry.resolve(n)
        except registry.LawError as exc:
            raise ValueError(str(exc)) from None
        return n
    raise ValueError(f"unknown law {name.strip()[:60]!r}; known: {', '.join(known_laws())}")


def parse_laws(text: str | None) -> list[str]:
    """``"A,B,C"`` -> resolved names (None or empty: :data:`DEFAULT_COMPARE`).  ValueError for an
    unknown name, a repeated one, or fewer than two."""
    if text is None or not text.strip():
        return list(DEFAULT_COMPARE)
    names = [resolve_law(p) for p in text.split(",") if p.strip()]
    seen = [n for i, n in enumerate(names) if n in names[:i]]
    if seen:
        raise ValueError(f"law {seen[0]!r} named twice")
    if len(names) < 2:
        raise ValueError(f"a comparison needs at least two laws, got {', '.join(names) or 'none'}")
    return names


def best_per_axis(metrics: Sequence[Mapping[str, Any]], metric: str) -> dict[str, list[int]]:
    """Per axis, the indices of the runs with the lowest ``metric`` (ties: all of them; a diverged run
    or a missing value never wins; no finite value: empty)."""
    out: dict[str, list[int]] = {}
    for ax in METRIC_AXES:
        vals = [(None if m.get("diverged") else m["axes"][ax].get(metric)) for m in metrics]
        ok = [v for v in vals if v is not None]
        best = min(ok) if ok else None
        out[ax] = [i for i, v in enumerate(vals) if best is not None and v == best]
    return out


def format_ranking(metrics: Sequence[Mapping[str, Any]], metric: str, labels: Sequence[str] | None = None) -> str:
    """One metric over N runs: per axis a value per run, ``*`` on the best, and the best law named."""
    names = list(labels) if labels else [str(m.get("controller", f"run {i}")) for i, m in enumerate(metrics)]
    w = max(12, *(len(n) + 1 for n in names))
    best = best_per_axis(metrics, metric)
    profiles = sorted({str(m.get("profile", "")) for m in metrics})
    lines = [f"{metric}: {', '.join(names)} (profile {', '.join(profiles)}; * = best per axis)",
             f"{'axis':<6} " + " ".join(f"{n:>{w}}" for n in names) + "  best"]
    for ax in METRIC_AXES:
        cells = []
        for i, m in enumerate(metrics):
            v = m["axes"][ax].get(metric)
            cells.append(_fmt(v, w - 1) + ("*" if i in best[ax] else " "))
        winner = ", ".join(names[i] for i in best[ax]) or "-"
        lines.append(f"{ax:<6} " + " ".join(cells) + f"  {winner}")
    for n, m in zip(names, metrics):
        if m.get("diverged"):
            lines.append(f"{n} DIVERGED: {m.get('divergence', '')}")
    return "\n".join(lines)


def format_rankings(metrics: Sequence[Mapping[str, Any]], labels: Sequence[str] | None = None,
                    metric_names: Sequence[str] = RANK_METRICS) -> str:
    """:func:`format_ranking` of every metric in ``metric_names``, blank-line separated."""
    return "\n\n".join(format_ranking(metrics, m, labels) for m in metric_names)

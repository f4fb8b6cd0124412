"""The paper's Sec. 4.2 claims next to what this project measures.

Kim & Suh (Drones 2024, 8(5), 179), Sec. 4.2, report for the proposed
controller and its PID on the spiral scenario (Eq. 41, Eq. 42 disturbances)
when each axis "converges", its "max error", and ψ's overshoot and settling.
:data:`PAPER` holds those figures as printed; :func:`measure` computes the
same quantities from a run's series (runner layout: a headless run's
``RunResult.series`` or a bag's ``BagRun.series``) with the definitions of
:mod:`quad_rbf_ipid.convergence` and the per-axis bands of :data:`BANDS`;
:func:`claim_rows` puts both side by side with a verdict per row and the
cause where it is known (doc/equations.md §17 and friends); :func:`profile_claims` runs
a profile's proposed and PID headless and does all of it.

Bands (``|e| <= band`` from then on, for at least ``MIN_HOLD_S`` = 1 s before the
end of the run = converged):

* x, y, z: **0.05 m** -- the paper's own max error after convergence on x
  (proposed, 0.05) and 5 % of the spiral's 1 m radius; it is also the band of
  doc/equations.md §15's settling time, so the two agree on position.
* φ, θ: **0.01 rad** (0.57°) -- the paper's φ max error after convergence
  (proposed) is 0.008 rad, so 0.01 is the tightest round band its own figure
  passes; doc/equations.md §15's 0.05 would call φ/θ converged while they keep several
  times that error (e.g. 0.029 / 0.023 rad after 3 s on paper_rbf_precision).
  The errors are against φ_d, θ_d of the position loop, so both start well
  outside either band (about -0.14 / -0.20 rad).
* ψ: **0.02 rad** -- 2 % of the 1 rad yaw step (the usual settling criterion),
  so ψ "settled" and ψ "converged" are the same number.

Verdict of a row ("yes" = reproduced), tolerances stated once here:

* a time (converged / settled at): within ``max(TIME_ABS_S, TIME_REL * claim)``
  of the printed figure (0.3 s or 25 %); "~" figures are treated the same;
* a max error: printed figures are read as bounds, reproduced when the measured
  error is at most ``(1 + ERROR_REL)`` times the claim (25 %);
* ψ overshoot: within ``OVERSHOOT_PP`` percentage points (5);
* PID ψ "oscillates 0.088-0.117 rad from ~8.5 s": the range of e_ψ over
  t >= 8.5 s has both ends within ``OSC_ABS`` (0.03 rad) of the printed ones;
* the summary "converges within 3 s on all six axes": every axis converged at
  or before 3 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid.convergence import HORIZON_S, Convergence, convergence, overshoot_pct, settling_time

#: convergence band per axis [m or rad] (see the module docstring for why)
BANDS: dict[str, float] = {"x": 0.05, "y": 0.05, "z": 0.05, "phi": 0.01, "theta": 0.01, "psi": 0.02}
UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad"}
#: the two laws the paper compares, and the variant names they run as here
PAPER_LAWS = ("proposed", "pid")
TIME_ABS_S, TIME_REL = 0.3, 0.25
ERROR_REL = 0.25
OVERSHOOT_PP = 5.0
OSC_ABS = 0.03
#: PID ψ "oscillates 0.088-0.117 rad from ~8.5 s"
PID_PSI_OSC = (8.5, 0.088, 0.117)
#: an axis must stay in its band at least this long [s] before the end of the run to count as converged
MIN_HOLD_S = 1.0


@dataclass(frozen=True)
class Claim:
    """One printed figure: the value (None: the paper gives none) and the text as printed."""

    value: float | None
    text: str


#: Sec. 4.2 as printed: per law, per axis (converges at [s], max error)
PAPER: dict[str, dict[str, tuple[Claim, Claim]]] = {
    "proposed": {
        "x": (Claim(1.145, "1.145 s"), Claim(0.05, "0.05")),
        "y": (Claim(1.449, "1.449 s"), Claim(0.221, "0.221")),
        "z": (Claim(1.5, "~1.5 s"), Claim(0.117, "0.117")),
        "phi": (Claim(1.9, "1.9 s"), Claim(0.008, "0.008")),
        "theta": (Claim(2.6, "~2.6 s"), Claim(0.25, "0.25")),
    },
    "pid": {
        "x": (Claim(1.532, "1.532 s"), Claim(0.125, "0.125")),
        "y": (Claim(1.844, "1.844 s"), Claim(0.236, "0.236")),
        "z": (Claim(6.316, "6.316 s"), Claim(0.161, "0.161")),
        "phi": (Claim(None, "–"), Claim(0.173, "0.173")),
        "theta": (Claim(0.6, "~0.6 s"), Claim(0.142, "0.142")),
    },
}
PAPER_PSI: dict[str, dict[str, Claim]] = {
    "proposed": {"overshoot": Claim(39.0, "39 %"), "settled": Claim(2.7, "~2.7 s")},
    "pid": {"overshoot": Claim(66.0, "66 %"), "settled": Claim(None, "oscillates 0.088–0.117 rad from ~8.5 s")},
}
PAPER_SUMMARY = {"proposed": Claim(3.0, "converges within 3 s on all six axes"), "pid": Claim(None, "–")}


# --------------------------------------------------------------------------- measurement
@dataclass
class Measured:
    """The claims' quantities of one run."""

    axes: dict[str, Convergence]
    psi_overshoot_pct: float | None
    psi_settling_s: float | None
    psi_err_range: tuple[float, float] | None      # (min, max) of e_psi over t >= PID_PSI_OSC[0]
    diverged: bool = False
    divergence: str | None = None
    steps: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "bands": dict(BANDS),
            "axes": {ax: {"band": c.band, "converged_at": c.converged_at, "max_error": c.max_error,
                          "max_error_from": c.max_error_from, "max_error_run": c.max_error_run}
                     for ax, c in self.axes.items()},
            "psi_overshoot_pct": self.psi_overshoot_pct, "psi_settling_s": self.psi_settling_s,
            "psi_err_range_after_8_5s": list(self.psi_err_range) if self.psi_err_range else None,
            "diverged": self.diverged, "divergence": self.divergence, "steps": self.steps,
        }


def errors(series: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Reference minus actual per metric axis, as doc/equations.md §15 (φ, θ against φ_d, θ_d; ψ against ψ_r)."""
    s, r, xd = series["state"], series["ref"], series["x_d"]
    ref = {"x": r[:, 0], "y": r[:, 1], "z": r[:, 2], "phi": xd[:, 1], "theta": xd[:, 2], "psi": r[:, 9]}
    return {ax: np.asarray(ref[ax], dtype=float) - s[:, i] for i, ax in enumerate(METRIC_AXES)}


def measure(series: Mapping[str, np.ndarray], *, diverged: bool = False, divergence: str | None = None,
            bands: Mapping[str, float] = BANDS) -> Measured:
    """The claims' quantities of a run (runner-layout series: ``t``, ``state``, ``ref``, ``x_d``)."""
    t = np.asarray(series["t"], dtype=float)
    es = errors(series)
    axes = {ax: convergence(t, es[ax], bands[ax], min_hold_s=MIN_HOLD_S) for ax in METRIC_AXES}
    psi = np.asarray(series["state"][:, 5], dtype=float)
    po = ps = rng = None
    if t.size:
        psi0, psi_r = float(psi[0]), float(series["ref"][-1, 9])
        po = overshoot_pct(psi, psi0, psi_r)
        ps = settling_time(t, psi, psi0, psi_r, min_hold_s=MIN_HOLD_S)
        sel = t >= PID_PSI_OSC[0] - 1e-9
        if sel.any():
            rng = (float(es["psi"][sel].min()), float(es["psi"][sel].max()))
    return Measured(axes=axes, psi_overshoot_pct=po, psi_settling_s=ps, psi_err_range=rng,
                    diverged=diverged, divergence=divergence, steps=int(t.size))


# --------------------------------------------------------------------------- verdicts
def time_verdict(measured: float | None, claim: float | None) -> tuple[str, str]:
    """(verdict, reason) of a converged/settled-at time [s] against the printed figure."""
    if claim is None:
        return "n/a", "no figure printed"
    if measured is None:
        return "no", "never converges"
    tol = max(TIME_ABS_S, TIME_REL * claim)
    d = measured - claim
    if abs(d) <= tol:
        return "yes", ""
    return "no", f"{abs(d):.2f} s {'later' if d > 0 else 'earlier'}"


def error_verdict(measured: float | None, claim: float | None) -> tuple[str, str]:
    """(verdict, reason) of a max error against the printed figure (read as a bound)."""
    if claim is None:
        return "n/a", "no figure printed"
    if measured is None:
        return "no", "no samples"
    if measured <= (1.0 + ERROR_REL) * claim:
        return "yes", ""
    return "no", f"{measured / claim:.1f}x the printed error"


def overshoot_verdict(measured: float | None, claim: float | None) -> tuple[str, str]:
    if claim is None:
        return "n/a", "no figure printed"
    if measured is None:
        return "no", "no step"
    d = measured - claim
    if abs(d) <= OVERSHOOT_PP:
        return "yes", ""
    return "no", f"{abs(d):.0f} points {'more' if d > 0 else 'less'}"


def oscillation_verdict(rng: tuple[float, float] | None) -> tuple[str, str]:
    if rng is None:
        return "no", f"run shorter than {PID_PSI_OSC[0]:g} s"
    lo, hi = PID_PSI_OSC[1], PID_PSI_OSC[2]
    if abs(rng[0] - lo) <= OSC_ABS and abs(rng[1] - hi) <= OSC_ABS:
        return "yes", ""
    return "no", f"e_ψ spans {rng[0]:.3f}…{rng[1]:.3f} rad"


# --------------------------------------------------------------------------- known causes
@dataclass(frozen=True)
class RunFacts:
    """What the known-cause notes look at: the profile's law parameters and the plant's inertia."""

    profile: str = ""
    ipid_gains_table2: bool = True        # ipid kp/ki/kd are Table 2's (8, 0.002, 1.6)
    pid_gains_table2: bool = True
    rbf_global: tuple[bool, ...] = (False,) * 4   # per control axis: b_w >> centre half-span (every H ~ 1)
    mbar_ratio: tuple[float, ...] = ()    # M_bar / (m, Ix, Iy, Iz)

    @staticmethod
    def from_params(profile: str, cparams: Any, plant: Any) -> "RunFacts":
        t2 = lambda kp, ki, kd: all(  # noqa: E731
            math.isclose(a, 8.0) and math.isclose(b, 0.002) and math.isclose(c, 1.6) for a, b, c in zip(kp, ki, kd))
        half = max(abs(c) for c in cparams.rbf.centers) if cparams.rbf.centers else 0.0
        glob = tuple(bool(half) and w / (half * s) > 3.0 for w, s in zip(cparams.rbf.width, cparams.rbf.center_scale))
        pp = plant.params
        ratio = tuple(mb / x for mb, x in zip(cparams.ipid.m_bar, (pp.m, pp.Ix, pp.Iy, pp.Iz)))
        return RunFacts(profile=profile, ipid_gains_table2=t2(cparams.ipid.kp, cparams.ipid.ki, cparams.ipid.kd),
                        pid_gains_table2=t2(cparams.pid.kp, cparams.pid.ki, cparams.pid.kd),
                        rbf_global=glob, mbar_ratio=ratio)


_AXIS_INDEX = {"z": 0, "phi": 1, "theta": 2, "psi": 3}


#: the known causes, once each (cited by the rows that are not reproduced)
CAUSES = {
    "position_loop": "x/y: the position loop every law shares (Eqs. 43–44 with doc/equations.md §7's gains; "
                     "the paper gives "
                     "none) has no integral action and leaves Eq. 42's x/y disturbance as an error of tenths of a "
                     "metre; the TDE cancels D_z while Eq. 44 assumes z̈_e + g (measured headless, "
                     "doc/results/paper.md)",
    "rbf_global": "rbf.width >> the centres' span: every Gaussian ≈ 1, the RBF output integrates E^T P B and "
                  "remembers the initial error: slow or no convergence on attitude (doc/equations.md §17)",
    "pid_design": "the paper gives no PID design: doc/equations.md §12 uses Table 2's gains as force/torque gains, one "
                  "reading among many",
    "pid_psi": "no consistent PID reading gives the paper's 66 % ψ overshoot (acceleration-level gains on ψ "
               "alone give 62–72 %; on every axis the cascade diverges; measured when this table was planned, "
               "not re-measured here)",
    "starts_inside": "the run starts inside the band (z(0) = z_r(0)) and never leaves it",
    "ipid_gains": "tuned I-PID gains, not Table 2's (see the profile's header)",
    "pid_gains": "tuned PID gains, not Table 2's (see the profile's header)",
    "mbar": "M_bar/I > 2 on attitude: the TDE loop is unstable (doc/equations.md §8)",
}


def known_causes(law: str, axis: str, m: Measured, facts: RunFacts, *, worse: bool) -> list[str]:
    """Keys of :data:`CAUSES` that explain a row that is not reproduced (may be empty: not established).

    ``worse``: the measured figure is slower / larger / never (rather than better than printed)."""
    if m.diverged:
        return ["mbar"] if law != "pid" and any(r >= 2.0 for r in facts.mbar_ratio[1:]) else []
    keys = []
    c = m.axes.get(axis)
    if c is not None and c.converged_at == 0.0:
        keys.append("starts_inside")
    if axis in ("x", "y"):
        keys.append("position_loop")
    if law == "pid":
        if facts.pid_gains_table2:
            keys.append("pid_design")
            if axis == "psi":
                keys.append("pid_psi")
        if not facts.pid_gains_table2:
            keys.append("pid_gains")
    else:
        i = _AXIS_INDEX.get(axis)
        if (worse and i is not None and i > 0 and law in ("proposed", "ipid_rbf", "robust_unfiltered")
                and facts.rbf_global[i]):
            keys.append("rbf_global")
        if not facts.ipid_gains_table2:
            keys.append("ipid_gains")
    return keys


# --------------------------------------------------------------------------- rows
@dataclass(frozen=True)
class Cell:
    """One law's side of a claim: the printed figure, the measured one, the verdict (yes / no / n/a),
    how it differs (``reason``) and the known causes (keys of :data:`CAUSES`; none: not established)."""

    paper: str
    measured: str
    verdict: str
    reason: str = ""
    causes: tuple[str, ...] = ()
    diverged: str | None = None

    def why(self) -> str:
        """The reason and the causes as one text ('' when reproduced)."""
        if self.verdict != "no":
            return ""
        parts = [self.reason] if self.reason else []
        if self.diverged:
            parts.append(f"diverged ({self.diverged})")
        parts += [CAUSES[c] for c in self.causes]
        if not self.causes and not self.diverged:
            parts.append("cause not established")
        return "; ".join(parts)


@dataclass
class Row:
    """One claim, with one :class:`Cell` per law."""

    claim: str
    axis: str
    cells: dict[str, Cell] = field(default_factory=dict)


def _t(v: float | None) -> str:
    return "never" if v is None else f"{v:.3f} s"


def _e(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


#: words of a verdict's reason that mean: slower / larger / missing than printed (not: better)
_WORSE_WORDS = ("never", "later", "x the printed", "no samples", "shorter")


def claim_rows(measured: Mapping[str, Measured], facts: RunFacts) -> list[Row]:
    """The claims table: one row per printed claim, one cell per law of ``measured`` (proposed, pid, or any
    law: each is held to the paper's figures for :func:`paper_law` of it)."""
    rows: list[Row] = []

    def cell(row: Row, law: str, paper: str, meas: str, vr: tuple[str, str], axis: str,
             worse: bool | None = None) -> None:
        verdict, reason = vr
        m = measured[law]
        causes: tuple[str, ...] = ()
        if verdict == "no":
            if worse is None:
                worse = any(w in reason for w in _WORSE_WORDS)
            causes = tuple(known_causes(law, axis, m, facts, worse=worse))
        row.cells[law] = Cell(paper, meas, verdict, reason, causes, m.divergence if m.diverged else None)

    for ax in ("x", "y", "z", "phi", "theta"):
        conv = Row(f"{ax}: converged at", ax)
        err = Row(f"{ax}: max error after convergence", ax)
        for law in measured:
            pc, pe = PAPER[paper_law(law)][ax]
            c = measured[law].axes[ax]
            cell(conv, law, pc.text, _t(c.converged_at), time_verdict(c.converged_at, pc.value), ax)
            flag = "" if c.converged else f" (after {HORIZON_S:g} s)"
            cell(err, law, pe.text, _e(c.max_error) + flag, error_verdict(c.max_error, pe.value), ax)
        rows += [conv, err]
    over = Row("ψ: overshoot", "psi")
    sett = Row("ψ: settled", "psi")
    summ = Row("summary", "all")
    for law in measured:
        m = measured[law]
        pp = PAPER_PSI[paper_law(law)]
        slow = m.psi_settling_s is None or m.psi_settling_s > PAPER_PSI["proposed"]["settled"].value + TIME_ABS_S
        cell(over, law, pp["overshoot"].text, "-" if m.psi_overshoot_pct is None else f"{m.psi_overshoot_pct:.1f} %",
             overshoot_verdict(m.psi_overshoot_pct, pp["overshoot"].value), "psi", worse=slow)
        if pp["settled"].value is None:       # PID: the oscillation claim
            rng = m.psi_err_range
            cell(sett, law, pp["settled"].text,
                 ("-" if rng is None else f"e_ψ {rng[0]:.3f}…{rng[1]:.3f} rad from {PID_PSI_OSC[0]:g} s")
                 + f", settled {_t(m.psi_settling_s)}", oscillation_verdict(rng), "psi")
        else:
            cell(sett, law, pp["settled"].text, _t(m.psi_settling_s),
                 time_verdict(m.psi_settling_s, pp["settled"].value), "psi")
        horizon = PAPER_SUMMARY["proposed"].value
        late = [ax for ax, c in m.axes.items() if c.converged_at is None or c.converged_at > horizon]
        meas = "all six by 3 s" if not late else "not by 3 s: " + ", ".join(late)
        if PAPER_SUMMARY[paper_law(law)].value is None:
            summ.cells[law] = Cell(PAPER_SUMMARY[paper_law(law)].text, meas, "n/a")
        elif not late:
            summ.cells[law] = Cell(PAPER_SUMMARY[paper_law(law)].text, meas, "yes")
        else:
            causes: list[str] = []
            for ax in late:
                causes += [k for k in known_causes(law, ax, m, facts, worse=True) if k not in causes]
            summ.cells[law] = Cell(PAPER_SUMMARY[paper_law(law)].text, meas, "no", "", tuple(causes),
                                   m.divergence if m.diverged else None)
    rows += [over, sett, summ]
    return rows


# --------------------------------------------------------------------------- headless, per profile
@dataclass
class ProfileClaims:
    profile: str
    measured: dict[str, Measured]
    rows: list[Row]
    duration_s: float

    def to_dict(self) -> dict[str, Any]:
        return {"profile": self.profile, "duration_s": self.duration_s,
                "measured": {k: v.to_dict() for k, v in self.measured.items()},
                "rows": [{"claim": r.claim, "axis": r.axis,
                          "laws": {law: {"paper": c.paper, "measured": c.measured, "verdict": c.verdict, "why": c.why(),
                                         "causes": list(c.causes)}
                                   for law, c in r.cells.items()}} for r in self.rows]}

    def reproduced(self) -> tuple[int, int]:
        """(rows reproduced, rows with a verdict) over both laws."""
        v = [c.verdict for r in self.rows for c in r.cells.values() if c.verdict != "n/a"]
        return sum(x == "yes" for x in v), len(v)


def committed_profiles() -> list[str]:
    """Names of the profiles found where named profiles are looked up (config/): ``paper``, ``tuned``, then by
    name; only those on the paper's plant model (Eq. 5): the claims are about the paper's scenario, and a
    vehicle profile (``plant.model: rigid_body``, doc/vehicles.md) is asked for by name."""
    from quad_rbf_ipid.profile import config_dirs, profile_names
    from sim_node.plant.config import load, plant_from_profile

    names = set().union(*(profile_names(d) for d in config_dirs() if d.is_dir()))
    names = {n for n in names if plant_from_profile(load(n)).model == "eq5"}
    return sorted(names, key=lambda n: (n != "paper", n != "tuned", n))


def profile_claims(profile: str, duration: float | None = None, *, engine_name: str | None = None,
                   laws: Sequence[str] = PAPER_LAWS) -> ProfileClaims:
    """Run ``profile`` headless as each of ``laws`` (default: proposed and pid) and compare with the
    paper's claims (a law other than pid is held to the proposed controller's figures)."""
    from sim_node.experiments.compare import resolve_law
    from sim_node.experiments.kernel import run_profile
    from sim_node.experiments.runner import profile_setup

    measured = {}
    for law in (resolve_law(x) for x in laws):
        r = run_profile(profile, law, duration, engine_name=engine_name)
        measured[law] = measure(r.series, diverged=r.diverged,
                                divergence=(f"{r.divergence} at t = {r.divergence_time:.3f} s" if r.diverged else None))
    prof, cparams, plant = profile_setup(profile, None, duration)
    facts = RunFacts.from_params(prof.name, cparams, plant)
    return ProfileClaims(profile=prof.name, measured=measured, rows=claim_rows(measured, facts),
                         duration_s=plant.duration)


# --------------------------------------------------------------------------- text
def _notes(pc: "ProfileClaims") -> tuple[dict[tuple[str, str], str], list[str]]:
    """Number the distinct why-not texts of a table: ({(claim, law): "[n]"}, ["[n] text", ...])."""
    index: dict[str, int] = {}
    refs: dict[tuple[str, str], str] = {}
    for r in pc.rows:
        for law, c in r.cells.items():
            parts = []
            if c.verdict != "no":
                continue
            if c.diverged:
                parts.append(f"diverged ({c.diverged})")
            parts += [CAUSES[k] for k in c.causes]
            if not parts:
                parts = ["cause not established"]
            nums = []
            for text in parts:
                if text not in index:
                    index[text] = len(index) + 1
                nums.append(index[text])
            refs[(r.claim, law)] = "".join(f"[{n}]" for n in nums)
    return refs, [f"[{n}] {text}" for text, n in index.items()]


def format_markdown(pc: "ProfileClaims") -> str:
    """One profile's claims table as Markdown: per law the printed figure, the measured one, whether it
    is reproduced (how it differs, and a numbered known cause); the causes listed under the table."""
    laws = list(pc.measured)
    ok, n = pc.reproduced()
    refs, notes = _notes(pc)
    head = "| claim | " + " | ".join(f"paper {law} | measured {law} | reproduced" for law in laws) + " |"
    sep = "|---|" + "---|---|---|" * len(laws)
    lines = [f"**Profile `{pc.profile}`** ({pc.duration_s:g} s run; {ok} of {n} claims reproduced)", "", head, sep]
    for r in pc.rows:
        cells = []
        for law in laws:
            c = r.cells[law]
            v = c.verdict + (f" ({c.reason})" if c.reason and c.verdict == "no" else "")
            v += (" " + refs[(r.claim, law)]) if (r.claim, law) in refs else ""
            cells.append(f"{c.paper} | {c.measured} | {v}")
        lines.append(f"| {r.claim} | " + " | ".join(cells) + " |")
    if notes:
        lines += [""] + [f"{x}  " for x in notes[:-1]] + [notes[-1]]
    return "\n".join(lines)


def format_text(pc: "ProfileClaims") -> str:
    """One profile's claims table as plain text (what ``quadsil claims`` prints): a line per claim and law."""
    ok, n = pc.reproduced()
    refs, notes = _notes(pc)
    lines = [f"paper's claims (Sec. 4.2) vs profile {pc.profile} ({pc.duration_s:g} s run): {ok} of {n} reproduced",
             f"{'claim':<32} {'law':<9} {'paper':<40} {'measured':<40} reproduced"]
    for r in pc.rows:
        for j, (law, c) in enumerate(r.cells.items()):
            v = c.verdict + (f" ({c.reason})" if c.reason and c.verdict == "no" else "")
            v += (" " + refs[(r.claim, law)]) if (r.claim, law) in refs else ""
            lines.append(f"{(r.claim if j == 0 else ''):<32} {law:<9} {c.paper:<40} {c.measured:<40} {v}")
    return "\n".join(lines + notes)


def definitions_markdown() -> str:
    """The stated definitions (for report.md and doc/results/claims.md)."""
    b = ", ".join(f"{ax} {BANDS[ax]:g} {UNITS[ax]}" for ax in METRIC_AXES)
    return (f"*Converged at*: the first time after which |e| stays within the axis' band for the rest of the run "
            f"(bands: {b}; ψ's 0.02 rad is 2 % of its 1 rad step), for at least {MIN_HOLD_S:g} s before the run "
            f"ends. *Max error after convergence*: max |e| from "
            f"then on (for an axis that never converges: from {HORIZON_S:g} s, marked \"(after {HORIZON_S:g} s)\"). "
            f"*ψ overshoot*: max excursion beyond ψ_r in % of the step; *settled*: converged within 2 % of the step. "
            f"Reproduced (yes): a time within max({TIME_ABS_S:g} s, {TIME_REL:.0%}) of the printed one; a max "
            f"error at most {1 + ERROR_REL:g}x the printed one (read as a bound); ψ overshoot within "
            f"{OVERSHOOT_PP:g} points; PID ψ's oscillation range within {OSC_ABS:g} rad at both ends; the summary: "
            "all six axes converged by 3 s. Errors are reference minus actual (doc/equations.md §15; φ, θ against "
            "φ_d, θ_d).")


def claims_for_runs(labels: Sequence[str], runs: Sequence[Any]) -> str:
    """Markdown section of ``quadsil report``: the claims' quantities measured on each bag, next to the
    paper's figures for the law it ran (proposed's for an I-PID variant, PID's for pid)."""
    lines = ["| claim | " + " | ".join(f"{lab} | paper ({paper_law(r.controller)})" for lab, r in zip(labels, runs))
             + " |", "|---|" + "---:|---:|" * len(runs)]
    ms = [measure(r.series, diverged=r.diverged, divergence=r.divergence) for r in runs]
    for ax in ("x", "y", "z", "phi", "theta"):
        conv, err = [], []
        for r, m in zip(runs, ms):
            pc, pe = PAPER[paper_law(r.controller)][ax]
            c = m.axes[ax]
            conv += [_t(c.converged_at), pc.text]
            err += [_e(c.max_error) + ("" if c.converged else f" (after {HORIZON_S:g} s)"), pe.text]
        lines.append(f"| {ax}: converged at | " + " | ".join(conv) + " |")
        lines.append(f"| {ax}: max error after convergence | " + " | ".join(err) + " |")
    ov, st = [], []
    for r, m in zip(runs, ms):
        pp = PAPER_PSI[paper_law(r.controller)]
        ov += ["-" if m.psi_overshoot_pct is None else f"{m.psi_overshoot_pct:.1f} %", pp["overshoot"].text]
        st += [_t(m.psi_settling_s), pp["settled"].text]
    lines.append("| ψ: overshoot | " + " | ".join(ov) + " |")
    lines.append("| ψ: settled | " + " | ".join(st) + " |")
    return "\n".join(lines)


def paper_law(controller: str) -> str:
    """Whose figures in the paper a law is held to: PID's for ``pid``, the proposed controller's otherwise."""
    return "pid" if controller == "pid" else "proposed"


# --------------------------------------------------------------------------- all profiles, the claims page
README_BEGIN = "<!-- claims:begin (generated by `quadsil claims --page doc/results/claims.md`; do not edit) -->"
README_END = "<!-- claims:end -->"


def all_claims(profiles: Sequence[str] | None = None, duration: float | None = None,
               engine_name: str | None = None, laws: Sequence[str] = PAPER_LAWS) -> list[ProfileClaims]:
    """:func:`profile_claims` of the named profiles (default: every committed profile)."""
    return [profile_claims(p, duration, engine_name=engine_name, laws=laws) for p in (profiles or committed_profiles())]


def claims_markdown(pcs: Sequence[ProfileClaims], *, definitions: bool = True) -> str:
    """Definitions, a one-line summary per profile and each profile's table (report.md, doc/results/claims.md)."""
    lines = [definitions_markdown(), ""] if definitions else []
    lines += ["| profile | reproduced (of the claims with a figure) |", "|---|---:|"]
    lines += [f"| `{pc.profile}` | {pc.reproduced()[0]} of {pc.reproduced()[1]} |" for pc in pcs]
    for pc in pcs:
        lines += ["", format_markdown(pc)]
    return "\n".join(lines)


def splice_readme(text: str, block: str) -> str:
    """``text`` with the part between :data:`README_BEGIN` and :data:`README_END` replaced by ``block``.
    ValueError if the markers are missing or out of order."""
    a, b = text.find(README_BEGIN), text.find(README_END)
    if a < 0 or b < a:
        raise ValueError(f"no claims markers in the page: add a line {README_BEGIN!r} and, below it, {README_END!r}")
    return text[:a + len(README_BEGIN)] + "\n" + block.rstrip("\n") + "\n" + text[b:]

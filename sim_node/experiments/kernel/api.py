"""The kernel's entry points: :func:`simulate_many` (a batch), :func:`simulate` and :func:`run_profile`
(one recorded run, drop-ins for :mod:`sim_node.experiments.runner`'s), with the reference path where the
kernel cannot run a case.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Callable, Sequence

import numpy as np

from quad_rbf_ipid.laws.controller import ControllerParams
from quad_rbf_ipid.metrics import after_window
from quad_rbf_ipid.profile import Profile
from sim_node.experiments.kernel.engines import _entry, _fill, engine
from sim_node.experiments.kernel.layout import (
    A_SS, A_SSA, BLOCK, H, I_DIST, I_M, I_PLANT, I_SENS, I_WIND, PLANT_RIGID, T_ACTIVE, T_DIV, T_DONE, WIND_DRYDEN,
)
from sim_node.experiments.kernel.laws import _recorded_signals
from sim_node.experiments.kernel.packing import BatchResult, Case, _alloc, _metrics, _series, _uncompiled
from sim_node.experiments.runner import RunResult, divergence_reason, jsonable, metrics_from_series, profile_setup
from sim_node.experiments.variations import NOMINAL, Variation
from sim_node.plant.config import PlantSetup


def engine_for(cparams: ControllerParams, requested: str | None = None, plant: PlantSetup | None = None) -> str:
    """:func:`engine` for a run of ``cparams``' law (on ``plant``, if given): ``python`` when the law, or
    something of the plant, has no compiled step (said once)."""
    eng = engine(requested)
    if eng == "kernel" and _uncompiled([Case(plant, cparams)]):  # type: ignore[arg-type]
        return "python"
    return eng


#: ``monitor(r, k, ss, ss_after) -> bool``: called between blocks (``k`` = a multiple of
#: :data:`BLOCK`) for every run ``r`` still going, with ``ss[a]`` = Σ e² of metric axis a over its
#: ``k`` logged samples and ``ss_after[a]`` the same over those with t >= 3 s; True stops the run
#: (``stopped = k``, not a divergence).  The same on both engines.
Monitor = Callable[[int, int, np.ndarray, np.ndarray], bool]


def simulate_many(
    cases: Sequence[Case],
    *,
    steps: int | None = None,
    record: bool = False,
    monitor: Monitor | None = None,
    parallel: bool | None = None,
    engine_name: str | None = None,
) -> list[BatchResult]:
    """Run every case (doc/equations.md §13 each); results in input order.

    ``steps``: samples per run (default: the first plant's duration / h; all
    runs of one call share it).  ``record``: also return each run's full
    series.  ``parallel``: spread runs over the cores (default: when more than
    one run).  ``engine_name``: ``kernel`` / ``python`` (see :func:`engine`).
    """
    if not cases:
        return []
    n = cases[0].plant.steps if steps is None else int(steps)
    slow = [] if engine(engine_name) == "python" else _uncompiled(cases)
    if engine(engine_name) == "python" or len(slow) == len(cases):
        return [_reference_case(c, n, record, monitor, r) for r, c in enumerate(cases)]
    if slow:                    # a batch mixing laws with and without a compiled step: split, keep the order
        fast = [r for r in range(len(cases)) if r not in set(slow)]
        sub_monitor = None if monitor is None else (
            lambda r, k, ss, sa: monitor(fast[r], k, ss, sa))       # the batch's run r is case fast[r]
        done = simulate_many([cases[r] for r in fast], steps=n, record=record, monitor=sub_monitor,
                             parallel=parallel, engine_name=engine_name)
        merged: list[BatchResult | None] = [None] * len(cases)
        for r, b in zip(fast, done):
            merged[r] = b
        for r in slow:
            merged[r] = _reference_case(cases[r], n, record, monitor, r)
        return merged  # type: ignore[return-value]
    arr = _alloc(cases, n, record, monitor is not None)
    P, Iv, Z, HIST, A, T, REC, FPH, sines = (arr[k] for k in ("P", "I", "Z", "HIST", "A", "T", "REC", "FPH", "SIN"))
    R = len(cases)
    M = int(Iv[0, I_M])
    h = float(P[0, H])
    vars_ = [c.variation or NOMINAL for c in cases]
    gusty = (Iv[:, I_PLANT] == PLANT_RIGID) & (Iv[:, I_WIND] == WIND_DRYDEN)
    any_stream = any(v.has_noise for v in vars_) or bool(gusty.any()) or bool(Iv[:, I_SENS].any())
    par = (R > 1) if parallel is None else bool(parallel)
    adv = _entry(par, noisy=any_stream)
    extra: tuple = ()
    if any_stream:                         # each run draws from its own streams inside the kernel
        extra = run_streams(vars_, arr["WS"])
    fill_sines_, fill_refs_ = _fill("fill_sines"), _fill("fill_refs")
    # Eq. 42's sines are read by the Eq. 5 plant and by a rigid body with the Eq. 42 terms on only: a batch
    # of rigid bodies without them skips the table (18 libm sines a sample, about a fifth of a step)
    sines_read = bool(((Iv[:, I_PLANT] != PLANT_RIGID) | (Iv[:, I_DIST] != 0)).any())
    if not sines_read:
        sines[:] = 0.0
    stopped: list[int | None] = [None] * R
    t0 = time.perf_counter()
    step = sines.shape[1]
    for k0 in range(0, n, step):
        if monitor is not None and k0:
            for r in np.nonzero(T[:, T_ACTIVE] == 1)[0]:
                if monitor(int(r), k0, A[r, A_SS:A_SS + 6].copy(), A[r, A_SSA:A_SSA + 6].copy()):
                    stopped[r] = k0
                    T[r, T_ACTIVE] = 0
        if not T[:, T_ACTIVE].any():
            break
        k1 = min(k0 + step, n)
        SIN = sines[:, :k1 - k0]
        if sines_read:
            fill_sines_(SIN, FPH, h, k0)
        REFT = arr["REF"][:, :k1 - k0]
        fill_refs_(REFT, arr["TRAJ"], arr["TP"], h, k0)
        adv(k0, k1, n, P, Iv, Z, HIST, A, T, *extra, SIN, REFT, REC, record)
    wall = time.perf_counter() - t0
    out = []
    for r, c in enumerate(cases):
        diverged = bool(T[r, T_DIV])
        k_done = int(T[r, T_DONE])
        reason = divergence_reason(tuple(Z[r, 0:12].tolist())) if diverged else None
        t_div = (k_done * h) if diverged else None
        name = c.name or c.cparams.variant
        series = _series(REC[r], k_done, h, M, _recorded_signals(c.cparams)) if record else None
        m = _metrics(A[r], h, controller=name, profile="", duration_s=n * h, diverged=diverged,
                     divergence=(f"{reason} at t = {t_div:.3f} s" if diverged else None))
        if stopped[r] is not None:
            m["stopped"] = stopped[r]
        if c.variation is not None:
            m["variation"] = c.variation.to_dict()
        out.append(BatchResult(metrics=m, diverged=diverged, divergence=reason, divergence_time=t_div,
                               steps=k_done, steps_planned=n, stopped=stopped[r], series=series, wall_s=wall / R))
    return out



def run_streams(variations: Sequence[Variation], WS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ST, STD) of the noisy entry points, a row per run: ``ST[r]`` its three PCG64 states (its
    odometry noise's, seeded from ``variations[r].noise_seed``; then ``WS[r]``, the Dryden wind's and the
    sensor's where packing left them, :func:`packing._pack_rigid`), ``STD[r]`` its 12 noise standard
    deviations."""
    R = len(variations)
    ST = np.empty((R, 12), dtype=np.uint64)
    so = np.empty((R, 4), dtype=np.uint64)
    _fill("seed_streams")(np.array([v.noise_seed for v in variations], dtype=np.uint64), so)
    ST[:, 0:4] = so
    ST[:, 4:12] = WS
    return ST, np.array([v.noise_std for v in variations], dtype=float)


def _reference_case(c: Case, n: int, record: bool, monitor: Monitor | None, index: int = 0) -> BatchResult:
    """The reference path for one case (what :func:`simulate_many` does without the kernel)."""
    from sim_node.experiments.variations import simulate_variation

    mon: Callable[[int, dict[str, list]], bool] | None = None
    if monitor is not None:
        def _mon(k: int, cols: dict[str, list]) -> bool:
            s = np.asarray(cols["state"])
            r = np.asarray(cols["ref"])
            xd = np.asarray(cols["x_d"])
            e = np.stack([r[:, 0] - s[:, 0], r[:, 1] - s[:, 1], r[:, 2] - s[:, 2],
                          xd[:, 1] - s[:, 3], xd[:, 2] - s[:, 4], r[:, 9] - s[:, 5]], axis=1)
            after = after_window(np.arange(k, dtype=float) * c.plant.h)
            return bool(monitor(index, k, np.sum(e * e, axis=0), np.sum(e[after] ** 2, axis=0)))
        mon = _mon
    res = simulate_variation(c.plant, c.cparams, c.variation, steps=n, controller_name=c.name or c.cparams.variant,
                             monitor=mon, check_every=BLOCK)
    m = dict(res.metrics)
    if c.variation is None:
        m.pop("variation", None)
    return BatchResult(metrics=m, diverged=res.diverged, divergence=res.divergence,
                       divergence_time=res.divergence_time, steps=res.steps, steps_planned=n,
                       stopped=m.get("stopped"), series=res.series if record else None, wall_s=res.wall_s)


def simulate(
    plant: PlantSetup,
    cparams: ControllerParams,
    variation: Variation | None = None,
    *,
    steps: int | None = None,
    controller_name: str = "",
    profile_name: str = "",
    engine_name: str | None = None,
) -> RunResult:
    """One recorded run, a drop-in for :func:`sim_node.experiments.runner.simulate` / ``simulate_variation``.

    The series come from the kernel; the metrics are computed from them by
    the same :func:`sim_node.experiments.runner.metrics_from_series` as the reference, so
    ``metrics.json`` is the reference's to the printed precision.
    """
    if engine(engine_name) == "python" or _uncompiled([Case(plant, cparams)]):
        from sim_node.experiments.runner import simulate as reference
        from sim_node.experiments.variations import simulate_variation

        if variation is None:
            return reference(plant, cparams, steps=steps, controller_name=controller_name, profile_name=profile_name)
        return simulate_variation(plant, cparams, variation, steps=steps, controller_name=controller_name,
                                  profile_name=profile_name)
    n = plant.steps if steps is None else int(steps)
    t0 = time.perf_counter()
    (b,) = simulate_many([Case(plant, cparams, variation, controller_name)], steps=n, record=True, parallel=False)
    wall = time.perf_counter() - t0
    metrics = metrics_from_series(
        b.series, h=plant.h, controller=controller_name or cparams.variant, profile=profile_name,
        duration_s=n * plant.h, diverged=b.diverged,
        divergence=(f"{b.divergence} at t = {b.divergence_time:.3f} s" if b.diverged else None))
    var = variation or NOMINAL
    if variation is not None:
        metrics["variation"] = var.to_dict()
    params = {"controller": jsonable(asdict(cparams)), "plant": jsonable(asdict(plant)), "engine": "kernel"}
    if variation is not None:
        params["variation"] = var.to_dict()
    return RunResult(
        controller=controller_name or cparams.variant, profile=profile_name, h=plant.h, steps_planned=n,
        series=b.series, metrics=metrics, diverged=b.diverged, divergence=b.divergence,
        divergence_time=b.divergence_time, wall_s=wall, params=params)


def run_profile(
    profile: str | Profile,
    controller: str | None = None,
    duration: float | None = None,
    *,
    engine_name: str | None = None,
) -> RunResult:
    """:func:`sim_node.experiments.runner.run_profile` on the chosen engine (default: the kernel when available)."""
    from sim_node.experiments.runner import run_profile as reference_run_profile

    prof, cparams, plant = profile_setup(profile, controller, duration)
    if engine(engine_name) == "python" or _uncompiled([Case(plant, cparams)]):
        return reference_run_profile(profile, controller, duration)
    return simulate(plant, cparams, controller_name=cparams.variant, profile_name=prof.name, engine_name="kernel")

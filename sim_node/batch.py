"""Fast batch path: many headless runs at once, vectorised across runs with numpy.

Every quantity of the plant (Eq. 5, RK4), the position loop (Eqs. 43–44),
the laws (PID, I-PID/TDE, RBF, robust term) and the mixer is an array with
the run index last (``(12, R)`` states, ``(4, R)`` per-axis signals,
``(M, 4, R)`` RBF weights), and each step performs exactly the floating-point
operations of the single-run loop, in the same order
(:func:`sim_node.variations.simulate_variation`, which is
:func:`sim_node.runner.simulate` plus noise and delay).  So the batch path
agrees with the single-run runner to rounding — bit for bit on a machine
whose numpy ``sin``/``exp`` equal the C library's (a test holds it to 1e-9).
Nothing mixes runs, so a run's numbers do not depend on which other runs
share its batch: chunking a sweep differently never changes its results.

What may differ between the runs of one call: every numeric parameter of
plant and controller, the variation (mass/inertia, disturbance, noise,
delay, initial state).  What must be equal within a group (runs are grouped
automatically by :func:`structure_key`): the step size and step count, the
variant, TDE memory and acceleration estimate, the reference trajectory,
``physical_rotors`` and the number of RBF centres.

Metrics are accumulated on the fly (SPEC §8/§10 definitions, per run), in
blocks of :data:`BLOCK` samples; ``record=True`` also returns the full series
in the layout of :class:`sim_node.runner.RunResult` (for tests).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from quad_rbf_ipid import METRIC_AXES
from quad_rbf_ipid import mixer as mix
from quad_rbf_ipid.laws.controller import _VARIANT_TERMS, ControllerParams
from quad_rbf_ipid.metrics import INPUTS, TOLERANCE, after_window
from quad_rbf_ipid.trajectory import make_reference
from sim_node.plant_config import PlantSetup
from sim_node.runner import ATTITUDE_LIMIT, POSITION_LIMIT, divergence_reason
from sim_node.variations import NOISE_BLOCK, NOMINAL, NoiseStream, Variation

#: samples buffered between metric updates (and the granularity of ``monitor``)
BLOCK = NOISE_BLOCK


@dataclass
class Case:
    """One run of a batch: plant, controller parameters and an optional variation."""

    plant: PlantSetup
    cparams: ControllerParams
    variation: Variation | None = None
    name: str = ""


@dataclass
class BatchResult:
    """What the batch path returns per run (a subset of RunResult, same metric dict layout)."""

    metrics: dict[str, Any]
    diverged: bool
    divergence: str | None
    divergence_time: float | None
    steps: int
    steps_planned: int
    stopped: int | None = None
    series: dict[str, np.ndarray] | None = None
    wall_s: float = 0.0


def structure_key(case: Case, steps: int | None = None) -> tuple:
    """Runs with equal keys can share one vectorised loop."""
    p = case.cparams
    plant = case.plant
    n = plant.steps if steps is None else int(steps)
    return (
        plant.h, n, p.h, p.variant, p.memory, p.accel_estimate, p.physical_rotors, len(p.rbf_centers),
        p.trajectory_type, p.trajectory_radius, p.trajectory_omega, p.trajectory_decay, p.trajectory_climb_rate,
        p.trajectory_psi, tuple(p.trajectory_center), p.trajectory_step_time, tuple(p.trajectory_step_size),
    )


#: ``monitor(k, acc) -> bool array (R,)``: called at block boundaries with the
#: accumulators (``acc.ss[a, r]`` = running Σe² of metric axis a, ``acc.active``);
#: True stops that run (``stopped``).
BatchMonitor = Callable[[int, "_Accumulators"], np.ndarray]


def simulate_batch(
    cases: Sequence[Case],
    *,
    steps: int | None = None,
    record: bool = False,
    monitor: BatchMonitor | None = None,
) -> list[BatchResult]:
    """Run every case; results in input order (see the module docstring)."""
    for c in cases:
        if c.cparams.tde_feedback == "applied":
            raise ValueError("the batch path implements tde_feedback command/auto only; "
                             "run tde_feedback: applied cases one by one (runner.simulate, sweep method single)")
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cases):
        groups.setdefault(structure_key(c, steps), []).append(i)
    out: list[BatchResult | None] = [None] * len(cases)
    for idx in groups.values():
        res = _Group([cases[i] for i in idx], steps).run(record=record, monitor=monitor)
        for i, r in zip(idx, res):
            out[i] = r
    return out  # type: ignore[return-value]


def _arr(values: Sequence[Any]) -> np.ndarray:
    return np.asarray(values, dtype=float)


class _Accumulators:
    """On-the-fly SPEC §10 metrics of every run (metric axes x y z phi theta psi)."""

    def __init__(self, R: int, h: float) -> None:
        self.h = h
        self.ss = np.zeros((6, R))              # Σ e²
        self.ss_after = np.zeros((6, R))        # Σ e² for t >= 3 s
        self.n_after = np.zeros(R, dtype=np.int64)
        self.max_after = np.full((6, R), -np.inf)
        self.last_bad = np.full((6, R), -1, dtype=np.int64)   # last sample with |e| >= tol
        self.first_good = np.full((6, R), -1, dtype=np.int64)  # first sample with |e| < tol
        self.psi_max = np.full(R, -np.inf)
        self.psi_ref_last = np.zeros(R)
        self.effort = np.zeros((4, R))          # Σ |U|
        self.chat = np.zeros((4, R))            # Σ |ΔU| for t >= 3 s
        self.n_chat = np.zeros(R, dtype=np.int64)
        self.u_last = np.zeros((4, R))
        self.count = np.zeros(R, dtype=np.int64)
        self.active = np.ones(R, dtype=bool)

    def update(self, k0: int, E: np.ndarray, psi: np.ndarray, psi_r: np.ndarray, U: np.ndarray,
               act: np.ndarray) -> None:
        """Fold samples k0 … k0+B-1: E (B, 6, R), psi/psi_r (B, R), U (B, 4, R), act (B, R) bool."""
        B = E.shape[0]
        if B == 0:
            return
        h = self.h
        k = np.arange(k0, k0 + B)
        t = k.astype(float) * h
        after = after_window(t)
        a = act[:, None, :]
        E0 = np.where(a, E, 0.0)
        self.ss += np.sum(E0 * E0, axis=0)
        Ea = E0[after]
        self.ss_after += np.sum(Ea * Ea, axis=0)
        self.n_after += np.sum(act[after], axis=0)
        absE = np.abs(E)
        if after.any():
            m = np.where(a[after], absE[after], -np.inf).max(axis=0)
            self.max_after = np.maximum(self.max_after, m)
        kk = k[:, None, None]
        bad = a & (absE >= TOLERANCE)
        lb = np.where(bad, kk, -1).max(axis=0)
        self.last_bad = np.maximum(self.last_bad, lb)
        good = a & (absE < TOLERANCE)
        first = np.where(good, kk, np.iinfo(np.int64).max).min(axis=0)
        has = good.any(axis=0)
        self.first_good = np.where((self.first_good < 0) & has, first, self.first_good)
        self.psi_max = np.maximum(self.psi_max, np.where(act, psi, -np.inf).max(axis=0))
        # last logged psi reference of each run
        n_act = act.sum(axis=0)
        any_act = n_act > 0
        last_idx = np.where(act, np.arange(B)[:, None], -1).max(axis=0)
        cols = np.arange(act.shape[1])
        self.psi_ref_last = np.where(any_act, psi_r[np.maximum(last_idx, 0), cols], self.psi_ref_last)
        Ua = np.where(act[:, None, :], U, 0.0)
        self.effort += np.sum(np.abs(Ua), axis=0)
        # |U_k - U_{k-1}| for k >= 1 with t_k >= 3 s (previous sample from the last block)
        prev = np.concatenate([self.u_last[None], U[:-1]], axis=0)
        dU = np.abs(U - prev)
        ok = act & after[:, None] & (k[:, None] >= 1)
        self.chat += np.sum(np.where(ok[:, None, :], dU, 0.0), axis=0)
        self.n_chat += ok.sum(axis=0)
        self.u_last = np.where(any_act[None, :], U[np.maximum(last_idx, 0), :, cols].T, self.u_last)
        self.count += n_act

    def metrics(self, r: int, *, controller: str, profile: str, duration_s: float, diverged: bool,
                divergence: str | None) -> dict[str, Any]:
        """SPEC §8 metrics dict of run r (the layout of quad_rbf_ipid.metrics.compute_metrics)."""
        h = self.h
        n = int(self.count[r])
        axes = {}
        for i, ax in enumerate(METRIC_AXES):
            lb, fg = int(self.last_bad[i, r]), int(self.first_good[i, r])
            if lb < 0:
                settling: float | None = 0.0
            elif lb == n - 1:
                settling = None
            else:
                settling = float((lb + 1) * h)
            na = int(self.n_after[r])
            axes[ax] = {
                "rmse": float(np.sqrt(self.ss[i, r] / n)) if n else None,
                "rmse_after_3s": float(np.sqrt(self.ss_after[i, r] / na)) if na else None,
                "max_abs_after_3s": float(self.max_after[i, r]) if na else None,
                "settling_time": settling,
                "first_reach": float(fg * h) if fg >= 0 else None,
            }
        psi_r = float(self.psi_ref_last[r]) if n else 1.0
        scale = abs(psi_r) if psi_r != 0.0 else 1.0
        out: dict[str, Any] = {
            "controller": controller, "profile": profile, "duration_s": float(duration_s), "steps": n,
            "axes": axes,
            "psi_overshoot_pct": float((self.psi_max[r] - psi_r) / scale * 100.0) if n else None,
            "diverged": bool(diverged),
        }
        if divergence:
            out["divergence"] = divergence
        if n:
            nc = int(self.n_chat[r])
            out["control_effort"] = {nm: float(self.effort[i, r] * h) for i, nm in enumerate(INPUTS)}
            out["chattering"] = {nm: (float(self.chat[i, r] / nc) if nc else None) for i, nm in enumerate(INPUTS)}
        return out


class _Group:
    """Runs that share one vectorised loop (same :func:`structure_key`)."""

    def __init__(self, cases: Sequence[Case], steps: int | None) -> None:
        self.cases = list(cases)
        c0 = self.cases[0]
        self.h = c0.plant.h
        self.n = c0.plant.steps if steps is None else int(steps)
        for c in self.cases:
            if abs(c.plant.h - c.cparams.h) > 1e-15:
                raise ValueError(f"plant step_size {c.plant.h} s differs from controller control_period {c.cparams.h} s")
        self.vars = [c.variation or NOMINAL for c in self.cases]
        self.plants = [v.apply(c.plant) for c, v in zip(self.cases, self.vars)]
        self._setup_plant()
        self._setup_controller()

    # -- constants, exactly as QuadrotorDynamics._build_fused / Controller._configure compute them ----
    def _setup_plant(self) -> None:
        rows: dict[str, list] = {k: [] for k in (
            "m_inv", "g", "ix_inv", "iy_inv", "iz_inv", "cyz", "czx", "cxy", "jr", "kd", "kd3", "kd4", "kd5",
            "A", "F", "P", "C", "GI", "b", "lb", "d")}
        for pl in self.plants:
            p, dp = pl.params, pl.disturbance
            ix_inv, iy_inv, iz_inv = 1.0 / p.Ix, 1.0 / p.Iy, 1.0 / p.Iz
            sc = dp.scale
            kd = sc * dp.k_drag
            gi3, gi4, gi5 = (ix_inv, iy_inv, iz_inv) if dp.attitude_as_torque else (1.0, 1.0, 1.0)
            for key, val in (
                ("m_inv", 1.0 / p.m), ("g", p.g), ("ix_inv", ix_inv), ("iy_inv", iy_inv), ("iz_inv", iz_inv),
                ("cyz", p.Iy - p.Iz), ("czx", p.Iz - p.Ix), ("cxy", p.Ix - p.Iy), ("jr", p.Jr), ("kd", kd),
                ("kd3", kd * gi3), ("kd4", kd * gi4), ("kd5", kd * gi5),
                ("A", [sc * a for a in dp.amplitude]), ("F", list(dp.frequency)), ("P", list(dp.phase)),
                ("C", [sc * c for c in dp.offset]), ("GI", [1.0, 1.0, 1.0, gi3, gi4, gi5]),
                ("b", pl.mixer.b), ("lb", pl.mixer.l * pl.mixer.b), ("d", pl.mixer.d),
            ):
                rows[key].append(val)
        for key, vals in rows.items():
            a = _arr(vals)
            setattr(self, "p_" + key, a.T.copy() if a.ndim == 2 else a)
        self.S0 = _arr([pl.initial_state for pl in self.plants]).T.copy()     # (12, R)

    def _setup_controller(self) -> None:
        ps = [c.cparams for c in self.cases]
        p0 = ps[0]
        h = self.h
        self.is_pid = p0.variant == "pid"
        self.use_rbf, self.use_robust, self.filtered = _VARIANT_TERMS.get(p0.variant, (False, False, True))
        self.ipid_only = p0.memory == "ipid_only"
        self.accel_vd = p0.accel_estimate == "velocity_difference"
        self.physical = p0.physical_rotors
        self.reference = make_reference(
            p0.trajectory_type, radius=p0.trajectory_radius, omega=p0.trajectory_omega,
            decay=p0.trajectory_decay, climb_rate=p0.trajectory_climb_rate, psi=p0.trajectory_psi,
            center=p0.trajectory_center, step_time=p0.trajectory_step_time, step_size=p0.trajectory_step_size)
        A = lambda f: _arr([f(p) for p in ps])                       # noqa: E731  (R,)
        A4 = lambda f: _arr([tuple(f(p)) for p in ps]).T.copy()      # noqa: E731  (4, R)
        self.pos_kp, self.pos_kd = A(lambda p: p.pos_kp), A(lambda p: p.pos_kd)
        self.c_g = A(lambda p: p.gravity)
        self.floor = A(lambda p: p.pos_min_thrust_ratio * p.gravity)
        self.kp, self.ki, self.kd = A4(lambda p: p.ipid_kp), A4(lambda p: p.ipid_ki), A4(lambda p: p.ipid_kd)
        self.m_bar = A4(lambda p: p.m_bar)
        self.pkp, self.pki, self.pkd = A4(lambda p: p.pid_kp), A4(lambda p: p.pid_ki), A4(lambda p: p.pid_kd)
        self.mg = A(lambda p: p.mass * p.gravity)
        # RBF: centres per axis = base centre * scale[axis]; k = -0.5 / b²
        self.M = len(p0.rbf_centers)
        self.Cc = self._centres(ps)                                  # (M, 4, R)
        self.K = A4(lambda p: [-0.5 / (b * b) for b in p.rbf_width])
        self.W0 = _arr([[list(p.rbf_w0) for _ in range(4)] for p in ps]).transpose(2, 1, 0).copy()   # (M, 4, R)
        self.hg = A4(lambda p: [h * g for g in p.rbf_gamma])
        self.sg = A4(lambda p: p.rbf_sigma)
        self.mu1, self.mu2 = A4(lambda p: p.mu1), A4(lambda p: p.mu2)
        self.hk = A4(lambda p: [h * k for k in p.kappa])
        self.beta, self.thr, self.rho0 = A4(lambda p: p.beta), A4(lambda p: p.threshold), A4(lambda p: p.rho0)
        self.p12, self.p22 = A(lambda p: p.p12), A(lambda p: p.p22)
        self.c_b, self.c_d = A(lambda p: p.mixer_b), A(lambda p: p.mixer_d)
        self.c_lb = A(lambda p: p.mixer_l * p.mixer_b)
        self.uz_lo, self.uz_hi = A(lambda p: p.u_z_min), A(lambda p: p.u_z_max)
        self.tq = _arr([tuple(p.torque_max) for p in ps]).T.copy()      # (3, R)
        wmax = [p.w_max if p.w_max > 0.0 else mix.hover_w_max(mix.MixerParams(p.mixer_b, p.mixer_l, p.mixer_d),
                                                                p.u_z_max) for p in ps]
        self.top = _arr([w * w for w in wmax])

    @staticmethod
    def _centres(ps: Sequence[ControllerParams]) -> np.ndarray:
        M = len(ps[0].rbf_centers)
        out = np.empty((M, 4, len(ps)))
        for r, p in enumerate(ps):
            for i in range(4):
                for j, c in enumerate(p.rbf_centers):
                    out[j, i, r] = c * p.rbf_center_scale[i]
        return out

    # -- the loop --------------------------------------------------------------
    def run(self, *, record: bool, monitor: BatchMonitor | None) -> list[BatchResult]:  # noqa: C901
        """Step every run of the group (SPEC §10 per run); see the module docstring."""
        R = len(self.cases)
        n, h = self.n, self.h
        hh, h6, hsq = 0.5 * h, h / 6.0, h * h
        sin, cos, sqrt, exp, where, npabs = np.sin, np.cos, np.sqrt, np.exp, np.where, np.abs
        maximum, minimum, concat = np.maximum, np.minimum, np.concatenate
        col = lambda *rows: np.stack([np.broadcast_to(np.asarray(r, dtype=float), (R,)) for r in rows])  # noqa: E731
        # plant constants, stacked per row block so RK4 works on (3, R) blocks
        m_inv = self.p_m_inv
        G3 = col(0.0, 0.0, self.p_g)                               # rows 6-8: "- g" on z only
        CI = col(self.p_cyz, self.p_czx, self.p_cxy)               # gyroscopic coefficients
        IINV = col(self.p_ix_inv, self.p_iy_inv, self.p_iz_inv)
        KD3 = col(self.p_kd3, self.p_kd4, self.p_kd5)
        SGN = np.array([[-1.0], [1.0], [0.0]])                    # -J_r Om theta_dot, +J_r Om phi_dot, none
        kdr, jr = self.p_kd, self.p_jr
        FA, FF, FP, FC, GI = self.p_A, self.p_F, self.p_P, self.p_C, self.p_GI
        pb, plb, pd = self.p_b, self.p_lb, self.p_d
        IA, IB, IJ = [10, 9, 10], [11, 11, 9], [10, 9, 9]

        def forcing(t: float) -> np.ndarray:
            return GI * (FA * sin(FF * t + FP) + FC)

        D = np.empty((3, R))

        def der(s: np.ndarray, fo: np.ndarray, f: np.ndarray, sjo: np.ndarray, ua: np.ndarray) -> np.ndarray:
            """Eq. 5 (the fused RK4 right-hand side of sim_node.dynamics, same operations)."""
            ang = s[3:6]
            C = cos(ang)
            Sn = sin(ang)
            cph, cth, cps = C[0], C[1], C[2]
            sph, sth, sps = Sn[0], Sn[1], Sn[2]
            cs = cph * sth
            D[0] = cs * cps + sph * sps
            D[1] = cs * sps - sph * cps
            D[2] = cph * cth
            trans = D * f - G3 + fo[0:3] - kdr * s[6:9]
            rot = (s[IA] * s[IB] * CI + sjo * s[IJ] + ua) * IINV + fo[3:6] - KD3 * s[9:12]
            return concat((s[6:], trans, rot))

        # controller constants
        LO = col(self.uz_lo, -self.tq[0], -self.tq[1], -self.tq[2])
        HI = col(self.uz_hi, self.tq[0], self.tq[1], self.tq[2])
        DIV = col(self.c_b, self.c_lb, self.c_lb, self.c_d)
        SY = np.array([[-1.0], [1.0]])
        SQ = np.array([[1.0], [-1.0], [-1.0], [1.0]])
        # controller state
        S = self.S0.copy()
        ig_ipid = np.zeros((4, R))
        ig_pid = np.zeros((4, R))
        u_prev = np.zeros((4, R))
        W = self.W0.copy()
        rho = self.rho0.copy()
        v1 = np.zeros((4, R))
        x1 = np.zeros((4, R))
        x2 = np.zeros((4, R))
        phi1 = phi2 = th1 = th2 = np.zeros(R)
        zero4 = np.zeros((4, R))
        xd = np.zeros((4, R))
        xd1 = np.zeros((4, R))
        xd2 = np.zeros((4, R))
        UA = np.empty((3, R))
        # noise and delay
        noisy = np.array([v.has_noise for v in self.vars])
        streams = [NoiseStream(v.noise_std, v.noise_seed) if v.has_noise else None for v in self.vars]
        any_noise = bool(noisy.any())
        nblk = np.zeros((R, NOISE_BLOCK, 12))
        delays = np.array([int(v.delay_steps) for v in self.vars], dtype=np.int64)
        dmax = int(delays.max()) if R else 0
        L = dmax + 1
        hist = np.zeros((L, 4, R))
        cols = np.arange(R)
        # bookkeeping
        acc = _Accumulators(R, h)
        active = acc.active
        div_reason: list[str | None] = [None] * R
        div_time: list[float | None] = [None] * R
        stopped: list[int | None] = [None] * R
        B = BLOCK
        bE = np.zeros((B, 6, R))
        bpsi = np.zeros((B, R))
        bpsir = np.zeros((B, R))
        bU = np.zeros((B, 4, R))
        bact = np.zeros((B, R), dtype=bool)
        rec: dict[str, list] | None = {k: [] for k in (
            "state", "ref", "x_d", "x_d_dot", "x_d_dd", "e", "e_dot", "u", "u_raw", "rotor_speeds",
            "dH", "eps", "eps_f", "rho", "W")} if record else None
        ref_fn = self.reference
        r_lim2 = POSITION_LIMIT * POSITION_LIMIT * 0.9999      # cheap superset test, exact check below
        t0w = time.perf_counter()
        k_last = n
        flushed = 0
        with np.errstate(all="ignore"):
            for k in range(n):
                j = k % B
                if j == 0 and k:
                    acc.update(k - B, bE, bpsi, bpsir, bU, bact)
                    flushed = k
                    if monitor is not None:
                        stop = np.asarray(monitor(k, acc), dtype=bool) & active
                        for r in np.nonzero(stop)[0]:
                            stopped[r] = k
                        active &= ~stop
                t = k * h
                # divergence (SPEC §10) on the true state: a cheap test over all runs, then the exact one
                if (not np.isfinite(S).all() or npabs(S[3:5]).max() > ATTITUDE_LIMIT
                        or (S[0] * S[0] + S[1] * S[1] + S[2] * S[2]).max() > r_lim2):
                    fin = np.isfinite(S).all(axis=0)
                    aph = npabs(S[3])
                    ath = npabs(S[4])
                    rr = sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2])
                    bad = active & (~fin | (aph > ATTITUDE_LIMIT) | (ath > ATTITUDE_LIMIT) | (rr > POSITION_LIMIT))
                    for r in np.nonzero(bad)[0]:
                        div_reason[r], div_time[r] = divergence_reason(tuple(S[:, r].tolist())), t
                    active &= ~bad
                    dead = ~active
                    S[:, dead] = self.S0[:, dead]     # park dead runs on finite numbers
                if not active.any():
                    k_last = k
                    break
                # measurement
                if any_noise:
                    if k % NOISE_BLOCK == 0:
                        for r, st in enumerate(streams):
                            if st is not None:
                                nblk[r] = st.next_block()
                    Sm = where(noisy, S + nblk[:, k % NOISE_BLOCK, :].T, S)
                else:
                    Sm = S
                # reference and position loop (Eqs. 41, 43-44)
                ref = ref_fn(t)
                rc = np.array(ref)[:, None]
                E3 = rc[6:9] + self.pos_kp * (rc[0:3] - Sm[0:3]) + self.pos_kd * (rc[3:6] - Sm[6:9])
                xe, ye = E3[0], E3[1]
                az = maximum(E3[2] + self.c_g, self.floor)
                ve = sqrt(xe * xe + ye * ye + az * az)
                psi = Sm[5]
                sp, cp = sin(psi), cos(psi)
                phi = (xe * sp - ye * cp) / ve
                theta = (xe * cp + ye * sp) / az
                if k == 0:
                    phid = phidd = thd = thdd = 0.0
                else:
                    phid = (phi - phi1) / h
                    thd = (theta - th1) / h
                    if k == 1:
                        phidd = thdd = 0.0
                    else:
                        phidd = (phi - 2.0 * phi1 + phi2) / hsq
                        thdd = (theta - 2.0 * th1 + th2) / hsq
                phi2, phi1 = phi1, phi
                th2, th1 = th1, theta
                xd[0], xd[1], xd[2], xd[3] = ref[2], phi, theta, ref[9]
                xd1[0], xd1[1], xd1[2], xd1[3] = ref[5], phid, thd, ref[10]
                xd2[0], xd2[1], xd2[2], xd2[3] = ref[8], phidd, thdd, ref[11]
                x = Sm[2:6]
                v = Sm[8:12]
                e = xd - x
                ed = xd1 - v
                # acceleration estimate (SPEC §6)
                if self.accel_vd:
                    a_est = zero4 if k == 0 else (v - v1) / h
                else:
                    a_est = zero4 if k < 2 else (x - 2.0 * x1 + x2) / hsq
                v1 = v.copy()
                x2, x1 = x1, x.copy()
                if self.is_pid:
                    ig_pid = ig_pid + e * h
                    u_raw = self.pkp * e + self.pki * ig_pid + self.pkd * ed
                    u_raw[0] = (self.mg + u_raw[0]) / (cos(Sm[3]) * cos(Sm[4]))
                    dh = eps = epsf = extra = zero4
                else:
                    if self.use_rbf or self.use_robust:
                        epb = self.p12 * e + self.p22 * ed
                    if self.use_rbf:
                        aa = e - self.Cc
                        bb = ed - self.Cc
                        G = exp(self.K * (aa * aa + bb * bb))
                        P = W * G
                        dh = P[0]
                        for jj in range(1, self.M):
                            dh = dh + P[jj]
                        W = W + self.hg * (epb * G - self.sg * W)
                    else:
                        dh = zero4
                    if self.use_robust:
                        si = self.mu1 * e + self.mu2 * ed
                        eps = rho * si
                        if self.filtered:
                            epsf = where((eps > self.thr) | (eps < -self.thr), eps, 0.0)
                        else:
                            epsf = eps
                        rho = rho + self.hk * (epb * si - self.beta * rho)
                        extra = dh + epsf
                    else:
                        eps = epsf = zero4
                        extra = dh
                    ig_ipid = ig_ipid + e * h
                    u_raw = u_prev + self.m_bar * (xd2 - a_est + self.kp * e + self.ki * ig_ipid + self.kd * ed + extra)
                # saturation (SPEC §2) and the TDE memory
                U = minimum(maximum(u_raw, LO), HI)
                if self.ipid_only and not self.is_pid:
                    u_prev = U - self.m_bar * extra
                else:
                    u_prev = U
                # inverse mixer (controller's coefficients): rows s, p, q, y
                vec = U / DIV
                A2 = 0.5 * (vec[[0, 0]] + vec[[3, 3]] * SY)                   # a13, a24
                Aq = 0.5 * (A2[[0, 1, 0, 1]] + vec[[1, 2, 1, 2]] * SQ)        # a1, a2, a3, a4
                if self.physical:
                    w = sqrt(minimum(maximum(Aq, 0.0), self.top))
                else:
                    w = np.copysign(sqrt(npabs(Aq)), Aq)
                # log sample k (true state)
                np.subtract(rc[0:3], S[0:3], out=bE[j, 0:3])
                np.subtract(phi, S[3], out=bE[j, 3])
                np.subtract(theta, S[4], out=bE[j, 4])
                np.subtract(ref[9], S[5], out=bE[j, 5])
                bpsi[j] = S[5]
                bpsir[j] = ref[9]
                bU[j] = U
                bact[j] = active
                if rec is not None:
                    rec["state"].append(S.copy())
                    rec["ref"].append(np.broadcast_to(rc, (12, R)).copy())
                    rec["x_d"].append(xd.copy())
                    rec["x_d_dot"].append(xd1.copy())
                    rec["x_d_dd"].append(xd2.copy())
                    rec["e"].append(e.copy())
                    rec["e_dot"].append(ed.copy())
                    rec["u"].append(U.copy())
                    rec["u_raw"].append(np.array(u_raw, dtype=float))
                    rec["rotor_speeds"].append(w.copy())
                    rec["dH"].append(np.broadcast_to(dh, (4, R)).copy())
                    rec["eps"].append(np.broadcast_to(eps, (4, R)).copy())
                    rec["eps_f"].append(np.broadcast_to(epsf, (4, R)).copy())
                    rec["rho"].append(rho.copy())
                    rec["W"].append(W.copy())
                # actuation delay
                if dmax:
                    hist[k % L] = w
                    w = hist[(k - delays) % L, :, cols].T
                # plant: forward mixer (plant's coefficients) and RK4 (Eq. 5)
                Q = w * npabs(w)
                q1, q2, q3, q4 = Q[0], Q[1], Q[2], Q[3]
                Uz = pb * (q1 + q2 + q3 + q4)
                UA[0] = plb * (q1 - q3)
                UA[1] = plb * (q4 - q2)
                UA[2] = pd * (-q1 + q2 - q3 + q4)
                om = w[0] - w[1] + w[2] - w[3]
                f = Uz * m_inv
                sjo = SGN * (jr * om)
                fb = forcing(t + hh)
                k1 = der(S, forcing(t), f, sjo, UA)
                k2 = der(S + hh * k1, fb, f, sjo, UA)
                k3 = der(S + hh * k2, fb, f, sjo, UA)
                k4 = der(S + h * k3, forcing(t + h), f, sjo, UA)
                S = S + h6 * (k1 + 2.0 * (k2 + k3) + k4)
        # flush the last partial block
        jn = k_last - flushed
        acc.update(flushed, bE[:jn], bpsi[:jn], bpsir[:jn], bU[:jn], bact[:jn])
        wall = time.perf_counter() - t0w
        results = []
        for r, c in enumerate(self.cases):
            diverged = div_reason[r] is not None
            name = c.name or c.cparams.variant
            m = acc.metrics(
                r, controller=name, profile="", duration_s=n * h, diverged=diverged,
                divergence=(f"{div_reason[r]} at t = {div_time[r]:.3f} s" if diverged else None))
            if stopped[r] is not None:
                m["stopped"] = stopped[r]
            if c.variation is not None:
                m["variation"] = c.variation.to_dict()
            series = None
            if rec is not None:
                series = self._series(rec, r, int(acc.count[r]))
            results.append(BatchResult(
                metrics=m, diverged=diverged, divergence=div_reason[r], divergence_time=div_time[r],
                steps=int(acc.count[r]), steps_planned=n, stopped=stopped[r], series=series, wall_s=wall / R))
        return results

    def _series(self, rec: dict[str, list], r: int, k_done: int) -> dict[str, np.ndarray]:
        out = {"t": np.arange(k_done, dtype=float) * self.h}
        for key, rows in rec.items():
            if key == "W":
                out[key] = np.asarray([x[:, :, r].T for x in rows[:k_done]], dtype=float).reshape(k_done, 4, self.M)
            else:
                out[key] = np.asarray([x[:, r] for x in rows[:k_done]], dtype=float).reshape(k_done, -1)
        return out


__all__ = ["BLOCK", "BatchResult", "Case", "simulate_batch", "structure_key"]

"""Micro-benchmark (issue #25 §6, idea 3): the rigid body's RK4 step for many runs at once, SIMD across runs.

    PYTHONPATH=. python benchmarks/bench_rigid_lanes.py [--profile hummingbird] [--lanes 16] [--switches-on]
        [--steps 200000] [--reps 7]

A PROTOTYPE, not the kernel: ``build(nb, L)`` compiles a loop that advances the flat 17-state of ``L`` runs
by RK4 steps of :func:`sim_node.experiments.kernel.rigid_body.rigid_step` (the same operations in the same
order, written lane-innermost in structure-of-arrays form: state ``[17, L]``, parameters ``[NP, L]``,
copied once into local arrays of fixed shapes so that LLVM knows their strides and that nothing aliases)
for LLVM's loop vectorizer to run the lanes four doubles to an AVX2 register.  Only the path of the
rigid-body batch figure is written (aerodynamics on, no ground contact, no Eq. 42 terms; the flapping and
rotor-inertia switches uniform across the lanes); the 12-vector decode would stay per lane
(:func:`sim_node.experiments.kernel.rigid_body._euler_state`: libm calls), and is timed on its own.

It prints one ``L``-lane step against ``L`` scalar ``rigid_step`` calls on the same states (and the decode
alone, to compare like with like), checks that every lane's state after 500 steps is bit for bit the
scalar one (IEEE add, mul, div and sqrt round the same in a vector lane; numba contracts nothing into FMA
by default), and counts packed (``vmulpd``, ``vsqrtpd``, ...) and scalar AVX instructions in the compiled
loop.  Measured 2026-12-24 (2 cores, shared): with 4 or 8 lanes LLVM unrolls the lane loop and leaves
the derivative scalar (0.6x the scalar step's time, from the layout alone); with 16 or 32 it vectorizes
it (0.2x: ~110 ns a run against ~510 ns).  Nothing is asserted: the machine may be shared.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from typing import Any, Callable

import numpy as np

LANES = 16


def build(nb: Any, L: int) -> Callable:  # noqa: C901 - the prototype is one flat function per stage
    """The compiled ``run_lanes(PL, S0, C0, Wl, flap, jr_on, n)`` for ``L`` lanes (``nb``: the numba module)."""
    from sim_node.experiments.kernel.layout import (
        NP_FIXED as NPL, H, RB_CDX, RB_CDY, RB_CDZ, RB_DIR, RB_G, RB_I, RB_IINV, RB_JR, RB_KD, RB_KDOWN, RB_KETA,
        RB_KFLAP, RB_KH, RB_KM, RB_KUP, RB_KZ, RB_M, RB_MINV, RB_R, RB_WMAX, RB_WMIN,
    )

    @nb.njit(nogil=True, error_model="numpy", cache=False, inline="always")
    def deriv(PL, X, C, Wl, D, flap, jr_on):
        """d/dt of ``X[:, l]`` for every lane ``l`` into ``D`` (``rigid_body._derivative``, aero on)."""
        for l in range(L):
            vx = X[3, l]
            vy = X[4, l]
            vz = X[5, l]
            qx = X[6, l]
            qy = X[7, l]
            qz = X[8, l]
            qw = X[9, l]
            wx = X[10, l]
            wy = X[11, l]
            wz = X[12, l]
            n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
            x = qx / n
            y = qy / n
            z = qz / n
            w = qw / n
            r00 = 1.0 - 2.0 * (y * y + z * z)
            r01 = 2.0 * (x * y - z * w)
            r02 = 2.0 * (x * z + y * w)
            r10 = 2.0 * (x * y + z * w)
            r11 = 1.0 - 2.0 * (x * x + z * z)
            r12 = 2.0 * (y * z - x * w)
            r20 = 2.0 * (x * z - y * w)
            r21 = 2.0 * (y * z + x * w)
            r22 = 1.0 - 2.0 * (x * x + y * y)
            ax = vx - Wl[0, l]
            ay = vy - Wl[1, l]
            az = vz - Wl[2, l]
            bx = r00 * ax + r10 * ay + r20 * az
            by = r01 * ax + r11 * ay + r21 * az
            bz = r02 * ax + r12 * ay + r22 * az
            k_eta = PL[RB_KETA, l]
            k_m = PL[RB_KM, l]
            k_h = PL[RB_KH, l]
            k_d = PL[RB_KD, l]
            k_z = PL[RB_KZ, l]
            k_flap = PL[RB_KFLAP, l]
            fx = 0.0
            fy = 0.0
            fz = 0.0
            mx = 0.0
            my = 0.0
            mz = 0.0
            for i in range(4):
                rx = PL[RB_R + 3 * i, l]
                ry = PL[RB_R + 3 * i + 1, l]
                rz = PL[RB_R + 3 * i + 2, l]
                o = X[13 + i, l]
                oo = o * o
                th = k_eta * oo
                lx = bx + (wy * rz - wz * ry)
                ly = by + (wz * rx - wx * rz)
                lz = bz + (wx * ry - wy * rx)
                hx = -o * k_d * lx
                hy = -o * k_d * ly
                hz = -o * k_z * lz
                th += k_h * (lx * lx + ly * ly)
                if flap:
                    mx += -k_flap * o * ly
                    my += k_flap * o * lx
                gx = hx
                gy = hy
                gz = th + hz
                fx += gx
                fy += gy
                fz += gz
                mx += ry * gz - rz * gy
                my += rz * gx - rx * gz
                mz += rx * gy - ry * gx + PL[RB_DIR + i, l] * k_m * oo
            nb_ = np.sqrt(bx * bx + by * by + bz * bz)
            fx -= nb_ * PL[RB_CDX, l] * bx
            fy -= nb_ * PL[RB_CDY, l] * by
            fz -= nb_ * PL[RB_CDZ, l] * bz
            if jr_on:
                o1 = X[13, l]
                o2 = X[14, l]
                o3 = X[15, l]
                o4 = X[16, l]
                h_rot = PL[RB_JR, l] * (PL[RB_DIR, l] * o1 + PL[RB_DIR + 1, l] * o2 + PL[RB_DIR + 2, l] * o3
                                        + PL[RB_DIR + 3, l] * o4)
                mx += h_rot * wy
                my -= h_rot * wx
            gfx = r00 * fx + r01 * fy + r02 * fz
            gfy = r10 * fx + r11 * fy + r12 * fz
            gfz = r20 * fx + r21 * fy + r22 * fz - PL[RB_M, l] * PL[RB_G, l]
            m_inv = PL[RB_MINV, l]
            iwx = PL[RB_I, l] * wx + PL[RB_I + 1, l] * wy + PL[RB_I + 2, l] * wz
            iwy = PL[RB_I + 3, l] * wx + PL[RB_I + 4, l] * wy + PL[RB_I + 5, l] * wz
            iwz = PL[RB_I + 6, l] * wx + PL[RB_I + 7, l] * wy + PL[RB_I + 8, l] * wz
            ex = mx - (wy * iwz - wz * iwy)
            ey = my - (wz * iwx - wx * iwz)
            ez = mz - (wx * iwy - wy * iwx)
            up = PL[RB_KUP, l]
            down = PL[RB_KDOWN, l]
            D[0, l] = vx
            D[1, l] = vy
            D[2, l] = vz
            D[3, l] = gfx * m_inv + 0.0
            D[4, l] = gfy * m_inv + 0.0
            D[5, l] = gfz * m_inv + 0.0
            D[6, l] = 0.5 * (qw * wx - qz * wy + qy * wz)
            D[7, l] = 0.5 * (qz * wx + qw * wy - qx * wz)
            D[8, l] = 0.5 * (-qy * wx + qx * wy + qw * wz)
            D[9, l] = 0.5 * (-qx * wx - qy * wy - qz * wz)
            D[10, l] = PL[RB_IINV, l] * ex + PL[RB_IINV + 1, l] * ey + PL[RB_IINV + 2, l] * ez + 0.0
            D[11, l] = PL[RB_IINV + 3, l] * ex + PL[RB_IINV + 4, l] * ey + PL[RB_IINV + 5, l] * ez + 0.0
            D[12, l] = PL[RB_IINV + 6, l] * ex + PL[RB_IINV + 7, l] * ey + PL[RB_IINV + 8, l] * ez + 0.0
            for i in range(4):
                c = C[i, l]
                o = X[13 + i, l]
                D[13 + i, l] = (up if c >= o else down) * (c - o)

    @nb.njit(nogil=True, error_model="numpy", cache=False, inline="always")
    def lanes_step(PL, S, C, Wl, X, K1, K2, K3, K4, flap, jr_on):
        """One RK4 step of every lane of ``S`` (``rigid_step`` without ground contact and decode):
        ``C`` the commands (clipped here), ``Wl`` the wind, ``X``, ``K1..K4`` scratch [17, L]."""
        for i in range(4):
            for l in range(L):
                lo = PL[RB_WMIN, l]
                hi = PL[RB_WMAX, l]
                ci = C[i, l]
                C[i, l] = lo if ci < lo else (hi if ci > hi else ci)
        deriv(PL, S, C, Wl, K1, flap, jr_on)
        for i in range(17):
            for l in range(L):
                X[i, l] = S[i, l] + 0.5 * PL[H, l] * K1[i, l]
        deriv(PL, X, C, Wl, K2, flap, jr_on)
        for i in range(17):
            for l in range(L):
                X[i, l] = S[i, l] + 0.5 * PL[H, l] * K2[i, l]
        deriv(PL, X, C, Wl, K3, flap, jr_on)
        for i in range(17):
            for l in range(L):
                X[i, l] = S[i, l] + PL[H, l] * K3[i, l]
        deriv(PL, X, C, Wl, K4, flap, jr_on)
        for i in range(17):
            for l in range(L):
                S[i, l] = S[i, l] + PL[H, l] / 6.0 * (K1[i, l] + 2.0 * (K2[i, l] + K3[i, l]) + K4[i, l])
        for l in range(L):
            qn = np.sqrt(S[6, l] * S[6, l] + S[7, l] * S[7, l] + S[8, l] * S[8, l] + S[9, l] * S[9, l])
            S[6, l] = S[6, l] / qn
            S[7, l] = S[7, l] / qn
            S[8, l] = S[8, l] / qn
            S[9, l] = S[9, l] / qn
        for i in range(13, 17):
            for l in range(L):
                lo = PL[RB_WMIN, l]
                hi = PL[RB_WMAX, l]
                s = S[i, l]
                S[i, l] = lo if s < lo else (hi if s > hi else s)

    @nb.njit(nogil=True, error_model="numpy", cache=False)
    def run_lanes(PL0, S0, C0, Wl0, flap, jr_on, n):
        """``n`` steps of the lanes (the state reset every 500), on local copies of fixed shapes: LLVM then
        knows their strides and that they alias nothing (what lets it vectorize across the lanes)."""
        PL = np.empty((NPL, L))
        for i in range(NPL):
            for l in range(L):
                PL[i, l] = PL0[i, l]
        Wl = np.empty((3, L))
        for i in range(3):
            for l in range(L):
                Wl[i, l] = Wl0[i, l]
        S = np.empty((17, L))
        C = np.empty((4, L))
        X = np.empty((17, L))
        K1 = np.empty((17, L))
        K2 = np.empty((17, L))
        K3 = np.empty((17, L))
        K4 = np.empty((17, L))
        acc = 0.0
        for k in range(n):
            if k % 500 == 0:
                for i in range(17):
                    for l in range(L):
                        S[i, l] = S0[i, l]
            for i in range(4):
                for l in range(L):
                    C[i, l] = C0[i, l]
            lanes_step(PL, S, C, Wl, X, K1, K2, K3, K4, flap, jr_on)
            acc += S[0, 0]
        out = S0.copy()
        for i in range(17):
            for l in range(L):
                out[i, l] = S[i, l]
        return acc, out

    return run_lanes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000, help="4-lane steps per timing (default 200 000)")
    ap.add_argument("--profile", default="hummingbird", help="rigid-body vehicle profile (default hummingbird)")
    ap.add_argument("--switches-on", action="store_true",
                    help="give every run a flapping coefficient and a rotor inertia (both 0 in the shipped profiles) "
                         "so that those terms are checked too")
    ap.add_argument("--lanes", type=int, default=LANES, help=f"runs stepped together (default {LANES})")
    ap.add_argument("--reps", type=int, default=7, help="timings (best and median printed)")
    a = ap.parse_args()
    lanes = a.lanes

    from sim_node.experiments import kernel as K
    if not K._jit():
        sys.exit(f"numba is not usable: {K._STATE['error']}")
    import numba as nb

    from sim_node.experiments.kernel import layout as LY, rigid_body as RB
    from sim_node.experiments.kernel.packing import _alloc
    from sim_node.experiments.variations import VariationSpec, draw_variation
    from sim_node.plant.config import load, plant_from_profile

    prof = load(a.profile)
    plant, cp = plant_from_profile(prof), replace(prof.controller(), variant="pid")
    cases = [K.Case(plant, cp, draw_variation(VariationSpec(), 0, i)) for i in range(lanes)]
    arr = _alloc(cases, 100, False)
    P, I, Z = arr["P"], arr["I"], arr["Z"]
    aero, ground, dist = bool(I[0, LY.I_AERO]), bool(I[0, LY.I_GROUND]), bool(I[0, LY.I_DIST])
    if not aero or ground or dist:
        sys.exit("the prototype covers aero on, no ground contact, no Eq. 42 terms only")
    if a.switches_on:
        P[:, LY.RB_KFLAP] = 2e-6 * (1.0 + 0.1 * np.arange(lanes))
        P[:, LY.RB_JR] = 3e-5 * (1.0 + 0.1 * np.arange(lanes))
    flap = bool(P[0, LY.RB_KFLAP] != 0.0)
    jr_on = bool(P[0, LY.RB_JR] != 0.0)
    rng = np.random.default_rng(1)
    b = LY.ZRB
    for r in range(lanes):                     # a hovering, tilted, turning start, different per lane
        Z[r, b + 2] = 1.0
        q = np.array([0.05, -0.03, 0.2, 1.0]) + rng.normal(0.0, 0.02, 4)
        Z[r, b + 6:b + 10] = q / np.linalg.norm(q)
        Z[r, b + 3:b + 6] = rng.normal(0.0, 0.5, 3)
        Z[r, b + 10:b + 13] = rng.normal(0.0, 0.3, 3)
        Z[r, b + 13:b + 17] = 500.0 + rng.normal(0.0, 20.0, 4)
    cmd = 520.0 + rng.normal(0.0, 30.0, (lanes, 4))
    wind = rng.normal(0.0, 2.0, (lanes, 3))
    SIN = np.zeros((1, 4, 18))

    run_lanes = build(nb, lanes)
    PL = np.ascontiguousarray(P.T)                       # [NP, L]
    C = np.ascontiguousarray(cmd.T)
    Wl = np.ascontiguousarray(wind.T)

    rs = RB.rigid_step

    @nb.njit(nogil=True)
    def run_scalar(P, Z0, cmd, wind, aero, ground, dist, SIN, n, decode):
        Z = Z0.copy()
        acc = 0.0
        for k in range(n):
            if k % 500 == 0:
                Z[:, :] = Z0
            for r in range(Z.shape[0]):
                if decode:
                    acc += rs(P[r], Z[r], cmd[r], wind[r], aero, ground, dist, False, SIN, 0, 0)[0]
                else:
                    acc += Z[r, 0]
        return acc, Z

    @nb.njit(nogil=True)
    def run_decode(Z0, n):
        Z = Z0.copy()
        acc = 0.0
        for k in range(n):
            for r in range(Z.shape[0]):
                acc += RB._euler_state(Z[r])[0]
        return acc

    S0 = np.ascontiguousarray(Z[:, b:b + 17].T)
    # bit for bit: one step, then 500 steps (the timing loops' span)
    _, S1 = run_lanes(PL, S0, C, Wl, flap, jr_on, 500)
    _, Z1 = run_scalar(P, Z, cmd, wind, aero, ground, dist, SIN, 500, True)
    same = np.array_equal(S1.T, Z1[:, b:b + 17])
    worst = float(np.max(np.abs(S1.T - Z1[:, b:b + 17])))
    n = a.steps
    tl, ts, td = [], [], []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        run_lanes(PL, S0, C, Wl, flap, jr_on, n)
        tl.append((time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        run_scalar(P, Z, cmd, wind, aero, ground, dist, SIN, n, True)
        ts.append((time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        run_decode(Z1, n)
        td.append((time.perf_counter() - t0) / n)
    asm = next(iter(run_lanes.inspect_asm().values()))
    packed = {k: asm.count(k) for k in ("vmulpd", "vaddpd", "vsubpd", "vdivpd", "vsqrtpd", "vmulsd", "vdivsd",
                                        "vsqrtsd")}
    ymm = asm.count("ymm")
    best = lambda xs: min(xs) * 1e9  # noqa: E731
    med = lambda xs: float(np.median(xs)) * 1e9  # noqa: E731
    print(f"{a.profile}: lanes {lanes}; flap {flap}, rotor inertia {jr_on}; {a.reps} timings of {n} steps")
    print(f"{lanes} scalar rigid_step (RK4, ground test, decode): best {best(ts):7.1f} ns, median {med(ts):7.1f} ns "
          f"({best(ts) / lanes:.1f} ns a run)")
    print(f"{lanes} scalar _euler_state (the decode alone)    : best {best(td):7.1f} ns, median {med(td):7.1f} ns "
          f"({best(td) / lanes:.1f} ns a run)")
    print(f"one {lanes}-lane RK4 step (no decode)             : best {best(tl):7.1f} ns, median {med(tl):7.1f} ns "
          f"({best(tl) / lanes:.1f} ns a run)")
    print(f"scalar RK4 without decode, by difference        : {(best(ts) - best(td)) / lanes:.1f} ns a run; "
          f"lanes/scalar {best(tl) / (best(ts) - best(td)):.2f}")
    print(f"bit for bit after 500 steps: {same} (largest difference {worst:.3g})")
    print(f"compiled {lanes}-lane loop: {ymm} ymm operands; " + ", ".join(f"{k} {v}" for k, v in packed.items()))


if __name__ == "__main__":
    main()

"""Which compiled build serves a call: the ahead-of-time build or numba's JIT, one core or ``prange``.

:func:`engine` is ``"kernel"`` when the compiled kernel is there, else ``"python"`` (the reference
path, announced once on stderr); ``QUADSIL_ENGINE=python`` forces the reference path.  "There" means
the ahead-of-time build of this very source (:mod:`sim_node.experiments.kernel_aot`; one-core work
without importing numba) or numba's JIT (:mod:`.build`), which parallel batches always take.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable

import numpy as np

from sim_node.experiments.kernel import build
from sim_node.experiments.kernel.build import _STATE, _jit
from sim_node.experiments.kernel.layout import CB, CD, CL, H, I_M, NI, NP_FIXED, NREC_FIXED, NT, NZ_FIXED, T_DIV
from sim_node.experiments.kernel.loop import (
    advance_parallel, advance_parallel_noisy, advance_serial, advance_serial_noisy,
)
from sim_node.experiments.kernel.noise import seed_streams
from sim_node.experiments.kernel.packing import _acc_init
from sim_node.experiments.kernel.tables import fill_refs, fill_sines

ENGINES = ("kernel", "python")


def _aot() -> Any:
    """The ahead-of-time build of this kernel (:mod:`sim_node.experiments.kernel_aot`) when one was made for
    this very source, numpy and Python, else None (checked once; ``QUADSIL_KERNEL_AOT=0`` or
    ``QUADSIL_ENGINE=python`` turn it off)."""
    if _STATE["aot"] is None:
        _STATE["aot"] = False
        env = os.environ
        if env.get("QUADSIL_KERNEL_AOT", "1").strip() not in ("0", "off", "no") and \
                env.get("QUADSIL_ENGINE", "").strip().lower() != "python":
            from sim_node.experiments import kernel_aot

            _STATE["aot"] = kernel_aot.load() or False
    return _STATE["aot"] or None


def _one_core_build() -> Any:
    """The ahead-of-time build, for one-core work, unless numba's kernel is already loaded in this
    process (a batch ran: tuning, sweeps, benchmarks): that one is then as fast or faster (both are
    compiled for this CPU; the JIT calls glibc's exp core, kernel.build._direct_libm) and costs
    nothing more to use.  None: use numba's."""
    if _STATE["jit"] and _STATE["warm"]:
        return None
    return _aot()


def _serial() -> Callable:
    """The one-core entry point: the ahead-of-time build's or numba's (:func:`_one_core_build`)."""
    aot = _one_core_build()
    return aot.advance_serial if aot is not None else advance_serial


def _fill(name: str) -> Callable:
    """The table and seeding helper ``name`` (``seed_streams``, ``fill_sines``, ``fill_refs``) of the
    one-core build (:func:`_one_core_build`), else numba's."""
    aot = _one_core_build()
    if aot is not None:
        return getattr(aot, name)
    return {"seed_streams": seed_streams, "fill_sines": fill_sines, "fill_refs": fill_refs}[name]


def _say_once(msg: str) -> None:
    if not _STATE["told"]:
        _STATE["told"] = True
        print(msg, file=sys.stderr)


def kernel_available() -> bool:
    """True when the compiled kernel is there: the ahead-of-time build for this source, or numba imports
    and the kernel compiles (or loads from numba's cache); checked once per process."""
    if not _STATE["checked"]:
        _STATE["checked"] = True
        if _aot() is not None:
            _STATE["ok"] = True
        else:
            _STATE["ok"] = _jit_ready()
    return bool(_STATE["ok"])


class _SayIfSlow:
    """Context manager: print ``msg`` on stderr once if the block is still running after ``after_s`` [s]
    (a numba compile, not a load from its cache: ``make venv`` fills the cache, kernel_aot.prepare_jit)."""

    def __init__(self, msg: str, after_s: float = 1.0) -> None:
        import threading

        self._timer = threading.Timer(after_s, lambda: print(msg, file=sys.stderr, flush=True))
        self._timer.daemon = True

    def __enter__(self) -> "_SayIfSlow":
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._timer.cancel()


def _jit_ready() -> bool:
    """numba's kernel compiled (or loaded from its cache) on a tiny case (once)."""
    if not _jit():
        return False
    if not _STATE["warm"]:
        try:
            with _SayIfSlow("quadsil: compiling the one-core kernel, once per install (~10 s)"):
                _warm()
            _STATE["warm"] = True
        except Exception as exc:  # noqa: BLE001 - compilation failed: reference path
            _STATE["error"] = f"{type(exc).__name__}: {exc}"
            _STATE["jit"] = False
            return False
    return True


def engine(requested: str | None = None) -> str:
    """The engine a headless run uses: ``kernel`` if asked (default) and available, else ``python``.

    A fallback from an asked-for (or default) kernel is said once per process on stderr.
    """
    req = (requested or os.environ.get("QUADSIL_ENGINE") or "kernel").strip().lower()
    if req not in ENGINES:
        raise ValueError(f"unknown engine {req!r}; expected one of {', '.join(ENGINES)}")
    if req == "python":
        return "python"
    if kernel_available():
        return "kernel"
    _say_once(f"quadsil: compiled kernel unavailable ({_STATE['error']}); running the reference Python path")
    return "python"


def set_threads(n: int) -> None:
    """Threads the parallel kernel uses in this process (no-op without numba)."""
    if _jit():
        nb = build.numba
        nb.set_num_threads(max(1, min(int(n), nb.config.NUMBA_NUM_THREADS)))



def _warm() -> None:
    """Compile (or load from the cache) every entry point on a tiny case."""
    P = np.zeros((1, NP_FIXED + 5))
    Iv = np.zeros((1, NI), dtype=np.int64)
    Iv[0, I_M] = 1
    Z = np.zeros((1, NZ_FIXED + 4))
    Z[0, 2] = 1.0
    P[0, H] = 0.001
    P[0, CB] = P[0, CL] = P[0, CD] = 1.0
    HIST = np.zeros((1, 1, 4))
    A = _acc_init(1)
    T = np.ones((1, NT), dtype=np.int64)
    T[:, T_DIV] = 0
    REC = np.zeros((1, 0, NREC_FIXED + 4))
    advance_serial(0, 1, 1, P, Iv, Z, HIST, A, T, np.zeros((1, 1, 18)), np.zeros((1, 1, 12)), REC, False)
    fill_refs(np.zeros((1, 1, 12)), np.zeros(1, dtype=np.int64), np.zeros((1, 13)), 0.001, 0)
    fill_sines(np.zeros((1, 1, 18)), np.zeros((1, 12)), 0.001, 0)


def _tiny(noisy: bool) -> tuple:
    """The arguments of one 1-sample run (to compile or load an entry point)."""
    P = np.zeros((1, NP_FIXED + 5))
    Iv = np.zeros((1, NI), dtype=np.int64)
    Iv[0, I_M] = 1
    T = np.zeros((1, NT), dtype=np.int64)
    extra = (np.zeros((1, 12), dtype=np.uint64), np.zeros((1, 12))) if noisy else ()
    return (0, 1, 1, P, Iv, np.zeros((1, NZ_FIXED + 4)), np.zeros((1, 1, 4)), _acc_init(1), T, *extra,
            np.zeros((1, 1, 18)), np.zeros((1, 1, 12)), np.zeros((1, 0, NREC_FIXED + 4)), False)


def _entry(par: bool, noisy: bool) -> Callable:
    """The entry point of a batch (``noisy``: with odometry noise): numba's prange kernel when ``par`` and
    it is usable (compiled or loaded on first use; if that fails, said once, one core from then on),
    else the one-core one (:func:`_one_core_build`)."""
    key = "noisy_parallel" if noisy else "parallel"
    if par and _jit_ready():
        if _STATE.get(key) is None:
            fn = advance_parallel_noisy if noisy else advance_parallel
            try:
                with _SayIfSlow(f"quadsil: compiling the parallel{' noisy' if noisy else ''} kernel, once per install "
                                "(~20-40 s)"):
                    fn(*_tiny(noisy))
                _STATE[key] = fn
            except Exception as exc:  # noqa: BLE001 - no threading layer: one core
                print(f"quadsil: parallel kernel unavailable ({type(exc).__name__}: {exc}); using one core",
                      file=sys.stderr)
                _STATE[key] = False
        if _STATE[key]:
            return _STATE[key]
    if not noisy:
        return _serial()
    aot = _one_core_build()
    return aot.advance_serial_noisy if aot is not None else advance_serial_noisy

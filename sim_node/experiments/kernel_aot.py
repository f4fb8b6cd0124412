"""The compiled kernel built ahead of time: a headless run without importing numba.

:mod:`sim_node.experiments.kernel` is compiled by numba when first used, and numba's cache makes that
a load rather than a compilation; but importing numba and loading its cache still cost about 0.3-0.4 s
of a ``quadsil sim`` process (measured: numba import 160-300 ms, cache load 150-220 ms, the 20 s run
itself 40 ms).  This module compiles the same functions once, with ``numba.pycc``, into a plain
extension module whose import needs numpy only:

* :func:`build` (``python -m sim_node.experiments.kernel_aot``; ``make venv`` runs it): the kernel's
  one-core entry points ``advance_serial`` and ``advance_serial_noisy`` (odometry noise) and their
  helpers ``seed_streams``, ``fill_refs``, ``fill_sines`` with the array types the kernel passes them;
* :func:`prepare_jit` (run by the same command after the build): numba's cache filled with every
  JIT entry point the commands use, the parallel batches included, so no user command compiles;
* :func:`load`: that module, if one was built for this very kernel source, numpy version, Python and
  CPU (the file name carries a hash of the four), else None.  The kernel then uses numba as before.

The build is compiled for this machine's CPU, as numba's JIT is (:func:`target_cpu`), so both run the
same instructions; a venv copied to a machine with another CPU finds no build for it and uses numba.

It is the kernel's own code compiled by the same compiler, not a third implementation: the kernel
tests hold whichever path a run takes to the reference at 1e-9, and a test holds the ahead-of-time
build to numba's JIT bit for bit.  Parallel batches (``prange``) still take the JIT kernel, which
tuning and sweeps import once per process anyway; without numba they run on one core.

Where: ``$QUADSIL_KERNEL_AOT_DIR`` if set, else where numba's cache of the kernel goes
(:func:`sim_node.experiments.kernel.cache_dir`: ``$NUMBA_CACHE_DIR``, else ``__pycache__`` next to the
kernel when writable, else ``$XDG_CACHE_HOME/quad_rbf_ipid/numba``); ``QUADSIL_KERNEL_AOT=0`` ignores
any build.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

#: the functions built, and their numba signatures (the dtypes and ranks :mod:`kernel` passes)
SIGNATURES = {
    "advance_serial": "void(i8, i8, i8, f8[:, :], i8[:, :], f8[:, :], f8[:, :, :], f8[:, :], i8[:, :], "
                      "f8[:, :, :], f8[:, :, :], f8[:, :, :], b1)",
    "advance_serial_noisy": "void(i8, i8, i8, f8[:, :], i8[:, :], f8[:, :], f8[:, :, :], f8[:, :], i8[:, :], "
                            "u8[:, :], f8[:, :], f8[:, :, :], f8[:, :, :], f8[:, :, :], b1)",
    "seed_streams": "void(u8[:], u8[:, :])",
    "fill_refs": "void(f8[:, :, :], i8[:], f8[:, :], f8, i8)",
    "fill_sines": "void(f8[:, :, :], f8[:, :], f8, i8)",
}
#: the kernel package's directory (every ``*.py`` in it is the build's source)
_KERNEL = Path(__file__).resolve().parent / "kernel"


#: /proc/cpuinfo's fields that name a CPU and what it can run (:func:`cpu_identity`)
_CPU_FIELDS = ("vendor_id", "cpu family", "model", "model name", "flags")


def cpu_identity(cpuinfo: str | None = None) -> str:
    """This machine's CPU as the build is compiled for it: the first processor's vendor, family, model,
    model name and instruction-set flags from ``/proc/cpuinfo`` (``cpuinfo``: that file's text), and
    ``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` when set; "" when the file is not there (not Linux) or
    has no ``flags`` line (aarch64's names its features otherwise: the build stays generic there).
    Read without importing numba or llvmlite (the build's point is a process that imports neither)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text(errors="replace")
        except OSError:
            return ""
    fields: dict[str, str] = {}
    for line in cpuinfo.split("\n\n", 1)[0].splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip() in _CPU_FIELDS:
            fields.setdefault(key.strip(), " ".join(value.split()))
    if "flags" not in fields:
        return ""
    env = os.environ
    return "; ".join([*(f"{k}={fields.get(k, '')}" for k in _CPU_FIELDS),
                      f"NUMBA_CPU_NAME={env.get('NUMBA_CPU_NAME', '')}",
                      f"NUMBA_CPU_FEATURES={env.get('NUMBA_CPU_FEATURES', '')}"])


def target_cpu(identity: str | None = None) -> str:
    """The CPU model the build is compiled for: ``host`` (this CPU, as numba's JIT compiles; numba's
    ``NUMBA_CPU_NAME`` wins when set) when :func:`cpu_identity` knows the CPU, else "" (numba.pycc's
    generic x86-64 / aarch64: slower, but it runs anywhere the architecture does)."""
    return "host" if (cpu_identity() if identity is None else identity) else ""


def tag() -> str:
    """Hash of what the build depends on: the kernel's sources (every file of the package,
    :func:`sim_node.experiments.kernel.build.source_hash`), numpy's version, Python's version, the
    architecture and the CPU it is compiled for (:func:`cpu_identity`): the module name carries it, so a
    stale build, or one made on another CPU (a venv copied to another machine), is never loaded."""
    import numpy

    from sim_node.experiments.kernel.build import source_hash

    h = hashlib.sha256(source_hash(_KERNEL).encode())
    h.update(f"{numpy.__version__} {sys.version} {platform.machine()} {sorted(SIGNATURES.items())}".encode())
    h.update(f" {cpu_identity()}".encode())
    return h.hexdigest()[:16]


def module_name() -> str:
    return f"quadsil_kernel_aot_{tag()}"


def build_dir() -> Path:
    """Where the build goes and is looked for: ``$QUADSIL_KERNEL_AOT_DIR``, else the kernel's cache
    directory (:func:`sim_node.experiments.kernel.cache_dir`, numba's rule)."""
    if os.environ.get("QUADSIL_KERNEL_AOT_DIR"):
        return Path(os.environ["QUADSIL_KERNEL_AOT_DIR"])
    from sim_node.experiments.kernel.build import cache_dir

    return cache_dir(_KERNEL)


def _path(name: str, where: Path) -> Path:
    return where / (name + importlib.machinery.EXTENSION_SUFFIXES[0])


def _sidecar(path: Path) -> Path:
    """The build's integrity record next to it: ``NAME.so.sha256`` (size and SHA-256 of the file)."""
    return path.with_name(path.name + ".sha256")


def _digest(path: Path) -> tuple[int, str]:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return path.stat().st_size, h.hexdigest()


def damaged(path: Path) -> str | None:
    """Why the build at ``path`` must not be loaded (no integrity record, size or SHA-256 not the
    recorded ones: a truncated or overwritten file would crash the process that maps it, SIGBUS or
    ld.so), or None: it is the file the build wrote."""
    try:
        size_s, _, sha = _sidecar(path).read_text().strip().partition(" ")
        size = int(size_s)
    except (OSError, ValueError):
        return f"no integrity record {_sidecar(path).name}"
    try:
        got_size = path.stat().st_size
        if got_size != size:
            return f"{got_size} bytes, the build wrote {size}"
        if _digest(path)[1] != sha:
            return "its SHA-256 is not the build's"
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    return None


def load(where: Path | None = None) -> Any:
    """The built module for this kernel, or None (no build, a stale one, a damaged one: said once on
    stderr, or one that does not import).  The file is checked against the size and SHA-256 the build
    recorded beside it (:func:`damaged`) before it is mapped."""
    name = module_name()
    path = _path(name, where or build_dir())
    if not path.is_file():
        return None
    why = damaged(path)
    if why is not None:
        print(f"quadsil: the ahead-of-time kernel {path} is damaged ({why}); not loading it, numba's JIT kernel "
              "runs instead (rebuild: python -m sim_node.experiments.kernel_aot)", file=sys.stderr)
        return None
    try:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    except Exception:  # noqa: BLE001 - an unreadable build is no build: numba's path
        return None
    return mod if all(hasattr(mod, f) for f in SIGNATURES) else None


def build(where: Path | None = None, *, quiet: bool = False, cpu: str | None = None) -> Path:
    """Compile the kernel's entry points into ``where`` (default :func:`build_dir`); returns the file.
    ``cpu``: the CPU model to compile for (default :func:`target_cpu`; "" numba.pycc's generic one, what
    benchmarks/bench_aot_target.py compares against).

    ``numba.pycc`` is pending deprecation in numba (0.57 on) with no replacement yet; the warning is
    silenced here.  A numba without it makes this raise, and headless runs keep numba's JIT kernel."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    from sim_node.experiments import kernel

    if not kernel._jit():
        raise RuntimeError(f"numba is not usable: {kernel._STATE['error']}")
    where = where or build_dir()
    where.mkdir(parents=True, exist_ok=True)
    name = module_name()
    cc = CC(name)
    # for this CPU, as numba's JIT compiles (numba.pycc's default, the generic architecture, ran one run
    # 7-12 % slower: benchmarks/bench_aot_target.py, doc/results/speed.md); the tag names the CPU, so no
    # other CPU loads this build
    cc.target_cpu = target_cpu() if cpu is None else cpu
    # compiled into a private folder beside the final place (same file system), then renamed into
    # place: a reader never sees a half-written file under the final name (an interrupted build
    # leaves no build); the integrity record (size, SHA-256) goes first, so load() can check it
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix=".kernel_aot-", dir=where))
    cc.output_dir = str(tmp)
    cc.verbose = False
    for fname, sig in SIGNATURES.items():
        cc.export(fname, sig)(getattr(kernel, fname).py_func)
    t0 = time.perf_counter()
    out = _path(name, where)
    try:
        cc.compile()
        built = _path(name, tmp)
        size, sha = _digest(built)
        side = _sidecar(built)
        side.write_text(f"{size} {sha}\n")
        os.replace(side, _sidecar(out))
        os.replace(built, out)
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    for old in where.glob("quadsil_kernel_aot_*"):
        if old not in (out, _sidecar(out)):
            old.unlink(missing_ok=True)            # builds for an older source
    if not quiet:
        print(f"kernel_aot: built {out} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


def prepare_jit() -> list[str]:
    """Compile into numba's cache (or load from it) every JIT entry point a command uses, so no user
    command compiles: the one-core ones (:func:`kernel._warm`; one-core work takes them once numba's
    kernel is loaded, after a parallel batch) with the noisy one and the noise seeding, and the parallel
    (``prange``) batches, quiet and noisy (:func:`kernel._entry`).  Returns what was prepared; raises
    when numba is not usable (headless runs then use the ahead-of-time build or the reference path)."""
    import numpy as np

    from sim_node.experiments import kernel

    if not kernel._jit_ready():
        raise RuntimeError(f"numba is not usable: {kernel._STATE['error']}")
    kernel.advance_serial_noisy(*kernel._tiny(True))
    kernel.seed_streams(np.zeros(1, dtype=np.uint64), np.zeros((1, 4), dtype=np.uint64))
    done = ["advance_serial", "advance_serial_noisy", "seed_streams", "fill_refs", "fill_sines"]
    for noisy in (False, True):
        kernel._entry(True, noisy)
        if kernel._STATE["noisy_parallel" if noisy else "parallel"]:
            done.append("advance_parallel_noisy" if noisy else "advance_parallel")
    return done


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_node.experiments.kernel_aot [--check]``: build (or, with --check, say whether a
    build for this source is there); exit 0 when there is one afterwards, 1 when not."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m sim_node.experiments.kernel_aot",
                                 description="Build the compiled kernel ahead of time (numba.pycc), so a headless "
                                 "run does not import numba.")
    ap.add_argument("--check", action="store_true", help="only say whether a build for this source exists")
    ap.add_argument("--no-jit", action="store_true", help="build only; do not also fill numba's cache with the "
                    "JIT entry points (one-core and parallel) the commands use")
    args = ap.parse_args(argv)
    if args.check:
        mod = load()
        print("kernel_aot: " + (f"built: {mod.__file__}" if mod else f"no build for this source in {build_dir()}"))
        return 0 if mod else 1
    code = 0
    try:
        build()
    except Exception as exc:  # noqa: BLE001 - no C compiler, no numba: the JIT kernel still works
        print(f"kernel_aot: not built ({type(exc).__name__}: {exc}); headless runs use numba's JIT kernel",
              file=sys.stderr)
        code = 1
    if not args.no_jit:
        t0 = time.perf_counter()
        try:
            done = prepare_jit()
            print(f"kernel_aot: numba's cache holds {', '.join(done)} ({time.perf_counter() - t0:.1f} s)",
                  file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - no numba: commands run one core / the reference path
            print(f"kernel_aot: JIT entry points not prepared ({type(exc).__name__}: {exc})", file=sys.stderr)
    return code if code else (0 if load() is not None else 1)


if __name__ == "__main__":
    sys.exit(main())

"""Count the rig's DDS threads that sleep 100 ms or more (the signature of Fast DDS's shared-memory port check).

Fast DDS 2.14's ``Port::healthy_check()`` sleeps 333 ms in ``clock_nanosleep`` while it opens a peer's
shared-memory port, inside the participant's send lock (doc/scheduling.md).  This samples, every
``--period`` s, every thread of every plant / controller / recorder process in the network namespace of
``--ns-of PID`` (default: this process's) and prints one line per episode where a thread named ``dds.*``
sat in ``clock_nanosleep`` for at least ``--min-ms``; it runs until that PID exits (or ^C).  Beside a
benchmark (Linux, root or the same user; costs ~7-10 % of a core at the default period):

    unshare -n bash -c 'ip link set lo up && (python benchmarks/watch_dds_sleeps.py --ns-of $$ &) &&
                        python benchmarks/bench_realtime.py'
"""

from __future__ import annotations

import argparse
import os
import sys
import time

#: what a rig node process's command line contains (executables and ``python -m`` modules)
NODE_MARKS = ("quad_rbf_ipid/plant", "quad_rbf_ipid/controller", "quad_rbf_ipid/recorder",
              "sim_node.rig.plant_node", "quad_rbf_ipid.controller_node", "sim_node.bag.recorder")
CLOCK_NANOSLEEP = "230"          # x86_64 syscall number, as /proc/PID/task/TID/syscall shows it


def _read(path: str) -> str | None:
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return None


def node_processes(net_ns: str) -> dict[str, str]:
    """pid -> the mark it matched, for the rig's node processes in network namespace ``net_ns``."""
    found = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if os.readlink(f"/proc/{pid}/ns/net") != net_ns:
                continue
        except OSError:
            continue
        cmd = (_read(f"/proc/{pid}/cmdline") or "").replace("\0", " ")
        mark = next((m for m in NODE_MARKS if m in cmd), None)
        if mark is not None:
            found[pid] = mark
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns-of", type=int, default=os.getpid(), help="watch this PID's network namespace until it exits")
    ap.add_argument("--period", type=float, default=0.01, help="sampling period [s] (default 0.01)")
    ap.add_argument("--min-ms", type=float, default=100.0, help="report sleeps at least this long [ms] (default 100)")
    args = ap.parse_args(argv)
    ns = os.readlink(f"/proc/{args.ns_of}/ns/net")
    started: dict[tuple[str, str], float] = {}
    names: dict[tuple[str, str], str] = {}
    procs: dict[str, str] = {}
    rescan = 0.0
    count = 0
    try:
        while os.path.exists(f"/proc/{args.ns_of}"):
            now = time.monotonic()
            if now - rescan > 0.5:
                procs, rescan = node_processes(ns), now
            for pid, mark in procs.items():
                try:
                    tids = os.listdir(f"/proc/{pid}/task")
                except OSError:
                    continue
                for tid in tids:
                    key = (pid, tid)
                    call = (_read(f"/proc/{pid}/task/{tid}/syscall") or "?").split()[:1]
                    if key not in names:
                        names[key] = (_read(f"/proc/{pid}/task/{tid}/comm") or "?").strip()
                    if call == [CLOCK_NANOSLEEP] and names[key].startswith("dds."):
                        started.setdefault(key, now)
                    elif key in started:
                        ms = (now - started.pop(key)) * 1000
                        if ms >= args.min_ms:
                            count += 1
                            print(f"{time.strftime('%H:%M:%S')} {mark} pid {pid} thread {names[key]}: "
                                  f"clock_nanosleep {ms:.0f} ms", flush=True)
            time.sleep(args.period)
    except KeyboardInterrupt:
        pass
    print(f"watch_dds_sleeps: {count} sleep(s) of >= {args.min_ms:g} ms in the rig's DDS threads", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

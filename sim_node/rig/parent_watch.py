"""End with the parent: ``python -m sim_node.rig.parent_watch --parent PID [--signal INT] -- CMD ARGS...``.

A child of ``quadsil run`` (or of the launch file) must not outlive its parent,
even when the parent is killed with SIGKILL and has no chance to stop it.
This wrapper asks Linux to send the child ``--signal`` (default SIGINT, which
every node of ours treats as "stop cleanly": the recorder drains and closes its
bag) when the parent dies (``prctl(PR_SET_PDEATHSIG)``), then *replaces itself*
with ``CMD`` (``execvp``: no extra process stays around; the setting survives
exec).  If the parent is already gone when the wrapper runs (it died between
fork and prctl), the command is not started at all (exit 1).

Caveat (Linux semantics): the signal is sent when the *thread* that forked the
child ends.  ``run_sil`` starts and stops every child from the thread that
calls it, and returns only when they are all stopped, so that is the same.

Elsewhere (no ``prctl``: not Linux) the wrapper says so on stderr and just
execs ``CMD``; the rig targets Linux.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import os
import signal
import sys

from quad_rbf_ipid.exit_codes import EXIT_CANNOT_RUN, EXIT_FAIL, EXIT_OK

PR_SET_PDEATHSIG = 1


def set_parent_death_signal(sig: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, sig)`` for this process; False where it is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def wrap(argv: list[str], parent: int | None = None, sig: int = signal.SIGINT) -> list[str]:
    """``argv`` run under this wrapper with ``parent`` (default: this process) as the parent to watch."""
    pid = os.getpid() if parent is None else int(parent)
    name = signal.Signals(sig).name.removeprefix("SIG")
    return [sys.executable, "-m", "sim_node.rig.parent_watch", "--parent", str(pid), "--signal", name, "--", *argv]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim_node.rig.parent_watch", description=__doc__.split("\n\n")[0])
    p.add_argument("--parent", type=int, required=True, help="pid of the parent to follow")
    p.add_argument("--signal", default="INT", help="signal sent on the parent's death (default INT)")
    p.add_argument("cmd", nargs=argparse.REMAINDER, help="-- CMD ARGS...")
    args = p.parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        p.error("no command given")
    try:
        sig = signal.Signals[f"SIG{args.signal.upper().removeprefix('SIG')}"]
    except KeyError:
        p.error(f"unknown signal {args.signal!r}")
    if not set_parent_death_signal(sig):
        print("parent_watch: no PR_SET_PDEATHSIG here; the child will not follow its parent's death",
              file=sys.stderr)
    elif os.getppid() != args.parent:             # the parent died before prctl took effect
        print(f"parent_watch: parent {args.parent} is gone; not starting {cmd[0]}", file=sys.stderr)
        return EXIT_FAIL
    try:
        os.execvp(cmd[0], cmd)
    except OSError as exc:
        print(f"parent_watch: cannot run {cmd[0]}: {exc.strerror}", file=sys.stderr)
        return EXIT_CANNOT_RUN
    return EXIT_OK  # pragma: no cover - execvp does not return


if __name__ == "__main__":
    sys.exit(main())

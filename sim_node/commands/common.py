"""Options shared by the run-like subcommands (``sim``, ``run``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Mapping

from quad_rbf_ipid.laws.controller import VARIANTS

#: ``--compare`` runs these two, in this order
COMPARE = ("proposed", "pid")


def add_run_options(p: argparse.ArgumentParser, *, out_default: str | None = None) -> None:
    """--controller, --profile, --duration, --out."""
    p.add_argument("--controller", choices=VARIANTS, default=None,
                   help="control law (default: the profile's `variant`)")
    p.add_argument("--profile", default="paper",
                   help="profile name in config/ (paper, paper_literal, ...) or a YAML path (default: paper)")
    p.add_argument("--duration", type=float, default=None, help="scenario length [s] (default: the profile's)")
    p.add_argument("--out", default=out_default, help="output folder")


def print_comparison(a: Mapping[str, Any], b: Mapping[str, Any], out: str | None) -> None:
    """``--compare`` output: whole-run and after-3-s RMSE tables of proposed (a) vs pid (b), and
    OUT/comparison.json with both metric sets when ``out`` is given."""
    from quad_rbf_ipid.metrics import format_comparison

    print(format_comparison(a, b, "rmse"))
    print()
    print(format_comparison(a, b, "rmse_after_3s"))
    if out:
        (Path(out) / "comparison.json").write_text(json.dumps({"proposed": a, "pid": b}, indent=2) + "\n")

"""Options shared by the run-like subcommands (``sim``, ``run``)."""

from __future__ import annotations

import argparse

from quad_rbf_ipid.laws.controller import VARIANTS


def add_run_options(p: argparse.ArgumentParser, *, out_default: str | None = None) -> None:
    """--controller, --profile, --duration, --out."""
    p.add_argument("--controller", choices=VARIANTS, default=None,
                   help="control law (default: the profile's `variant`)")
    p.add_argument("--profile", default="paper",
                   help="profile name in config/ (paper, paper_literal, ...) or a YAML path (default: paper)")
    p.add_argument("--duration", type=float, default=None, help="scenario length [s] (default: the profile's)")
    p.add_argument("--out", default=out_default, help="output folder")

"""``quadsil replay BAG [--rate R] [--loop] [--topics ...]``: republish a bag like ``ros2 bag play``."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from sim_node.bag.replay import add_arguments

    p = sub.add_parser(
        "replay", help="republish a recorded bag with its timing and /clock (like ros2 bag play)",
        description="Publish the bag's messages (raw CDR, as recorded) in log-time order, paced by their "
        "recorded times divided by --rate, /clock included, so RViz, Foxglove or a controller under test "
        "can consume a recorded run (nodes with use_sim_time follow the bag's /clock).  /rosout is not "
        "replayed unless named in --topics.")
    add_arguments(p)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from sim_node.bag.replay import run

    return run(args)

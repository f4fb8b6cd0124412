"""``quadsil bag-recover BAG``: make a bag readable after its recorder was killed."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bag-recover", help="repair a bag whose recorder was killed (rebuild MCAP summary and metadata.yaml)",
        description="Like `ros2 bag reindex`, and it also repairs the MCAP file: keep every complete chunk of "
        "BAG's .mcap (the recorder flushes one every 0.25 s), rewrite a complete, indexed MCAP and a new "
        "metadata.yaml.  Damage is found with the bag's checksums (chunk, data-section and summary CRC-32s): "
        "a chunk that fails its CRC is dropped and named (its time range), the rest is kept; a broken "
        "metadata.yaml is rebuilt.  A bag that is complete and whose checksums match is left alone.  Exit 0 "
        "when the bag is readable afterwards, 1 when nothing could be recovered.")
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directory")
    p.add_argument("--keep-original", action="store_true", help="keep the cut file as <name>.mcap.truncated")
    p.add_argument("--force", action="store_true", help="rewrite even a complete bag")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from sim_node.bag.recover import RecoverError, recover

    code = 0
    for bag in args.bags:
        try:
            res = recover(bag, keep_original=args.keep_original, force=args.force)
        except (RecoverError, OSError, ValueError) as exc:      # BagError is a ValueError: one line
            print(f"quadsil bag-recover: error: {exc}", file=sys.stderr)
            code = 1
            continue
        print(res.describe())
    return code

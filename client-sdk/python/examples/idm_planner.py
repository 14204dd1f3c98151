#!/usr/bin/env python3
"""Example planner: IDM gap keeping (macro action `gap_keeping`), like `rulesim plan --planner idm`.

    python3 client-sdk/python/examples/idm_planner.py --instance NAME [--episodes N]

Needs the iceoryx2 Python binding: `pip install -r client-sdk/python/requirements.txt`.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from rulesim_client import Attachment, ServerVanished, wire  # noqa: E402


class IdmPlanner:
    """Keeps the gap with IDM at 14 m/s: the server's `gap_keeping` primitive."""

    name = "idm"

    def act(self, snapshot):
        return wire.macro(snapshot, wire.GAP_KEEPING)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", required=True)
    ap.add_argument("--episodes", type=int, default=None)
    ap.add_argument("--name", default="idm", help="planner name reported in results")
    args = ap.parse_args()
    planner = IdmPlanner()
    planner.name = args.name
    try:
        n = Attachment(args.instance).run(planner, max_episodes=args.episodes)
    except (ServerVanished, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"{n} episodes", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

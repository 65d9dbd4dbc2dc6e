"""``tandem bench NAME [options]``: run one benchmark (each prints its figures and a peer ratio).

Names: bus, recorder, mpc, planner, sim, agent, deployment, realtime, campaign, fuzz, security,
link.
"""

from __future__ import annotations

import importlib
import sys

BENCHMARKS = {
    "bus": "benchmarks.bench_bus",
    "recorder": "benchmarks.bench_recorder",
    "views": "benchmarks.bench_views",
    "replay": "benchmarks.bench_replay",
    "mpc": "benchmarks.bench_mpc",
    "planner": "benchmarks.bench_planner",
    "sim": "benchmarks.bench_sim",
    "agent": "benchmarks.bench_agent",
    "deployment": "benchmarks.bench_deployment",
    "realtime": "benchmarks.bench_realtime",
    "campaign": "benchmarks.bench_campaign",
    "fuzz": "benchmarks.bench_fuzz",
    "security": "benchmarks.bench_security",
    "link": "benchmarks.bench_link",
}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help") or args[0] not in BENCHMARKS:
        print(__doc__)
        return 0 if args and args[0] in ("-h", "--help") else 2
    module = importlib.import_module(BENCHMARKS[args[0]])
    return int(module.main(args[1:]) or 0)


if __name__ == "__main__":
    raise SystemExit(main())

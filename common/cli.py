"""``tandem``: one command that fronts every service and tool.

Each subcommand is a module with ``main(argv) -> int``; ``tandem <sub> --help`` is that
module's own help. Modules are imported only when their subcommand runs, so the command
starts fast.
"""

from __future__ import annotations

import importlib
import sys

from common.tools.boundary import run, version

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "router": ("common.router", "run a Zenoh router (zenoh-python, router mode)"),
    "certs": ("common.security.command", "make a CA, host certificates and bus passwords"),
    "record": ("services.recorder.service", "record tandem/** to MCAP and stream to Rerun"),
    "replay": ("services.recorder.replay", "replay an MCAP run to Rerun or back onto the bus"),
    "up": ("services.launcher.up", "start the whole deployment (router + all services)"),
    "planner": ("services.planner.service", "the lattice global planner + footstep planner"),
    "mpc": ("services.central_mpc.service", "the central ZMP-preview MPC"),
    "agent": ("services.robot_agent.service", "one robot agent (--robot 1|2)"),
    "sim": ("services.simulator.service", "the MuJoCo simulator"),
    "reproduce": ("reproduction.figures", "reproduce a figure of the paper"),
    "bench": ("benchmarks.run", "run a benchmark"),
    "campaign": ("campaign.command", "run random trials of a distribution; success rate"),
    "status": ("common.tools.status", "every service's health in one table"),
    "topics": ("common.tools.topics", "the keys on the live bus: types, rates, publishers"),
    "echo": ("common.tools.echo", "print the decoded messages on a key"),
    "send": ("common.tools.send", "put a command and wait for the service's answer"),
    "params": ("common.tools.params", "a service's parameters, or one of them"),
}


def usage() -> str:
    width = max(len(name) for name in SUBCOMMANDS)
    lines = [
        "usage: tandem <command> [options]   (tandem <command> --help for its options)",
        "       tandem --version",
        "",
        "commands:",
    ]
    lines += [f"  {name.ljust(width)}  {text}" for name, (_, text) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if args[0] in ("-V", "--version"):
        print(f"tandem {version()}")
        return 0
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"tandem: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return run(name, module.main, rest)


if __name__ == "__main__":
    raise SystemExit(main())

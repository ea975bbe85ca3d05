"""``dirac``: the command line. Each subcommand lives in its own module."""

from __future__ import annotations

import argparse
import sys

from ..sim import arenas
from ..world.errors import MapFormatError
from ..world.grid import CellError
from . import demo, launch, lifelong, mapf, render, sim, spy, viz

COMMANDS = {"mapf": mapf, "lifelong": lifelong, "sim": sim, "launch": launch, "demo": demo, "spy": spy,
            "viz": viz, "render": render}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dirac", description="DiRAC: decentralised coordination of warehouse robot fleets."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in COMMANDS.items():
        p = sub.add_parser(name, help=module.HELP, description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if argv is None and args.command == "sim" and not args.no_huge_arenas:
        # the command line's own process (not a caller's): glibc's malloc on
        # huge pages too, which only a process started so can have (arenas.py)
        arenas.restart_with_huge_malloc()
    try:
        return args.run(args)
    except (MapFormatError, CellError, ValueError, OSError) as e:
        print(f"dirac {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dirac {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

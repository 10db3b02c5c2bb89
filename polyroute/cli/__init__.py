"""The ``polyroute`` command line: thin subcommands that parse, call the library, print or write.

Each subcommand lives in its own module of this package, exposing ``register(subparsers)`` which
adds its parser and sets ``func`` to a callable ``(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from polyroute.cli.pipes import run_piped
from polyroute.errors import PolyrouteError

#: Subcommand modules, in the order ``polyroute --help`` lists them.
COMMANDS: tuple[str, ...] = ("demo", "decompose", "encode", "plan", "route", "view", "study")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="polyroute",
        description="Plan how a robot re-routes a cable through a 3-D work cell.",
    )
    parser.add_argument("--version", action="version", version=_version())
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"polyroute.cli.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    return run_piped(lambda: _run(argv))


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    _show_polyroute_notes()
    try:
        return int(args.func(args) or 0)
    except PolyrouteError as exc:
        print(f"polyroute {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"polyroute {args.command}: interrupted", file=sys.stderr)
        return 130


def _show_polyroute_notes() -> None:
    """Show the INFO notes of the polyroute logger (a one-off kernel compile) on stderr."""
    logger = logging.getLogger("polyroute")
    if not any(getattr(h, "_polyroute_cli", False) for h in logger.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("polyroute: %(message)s"))
        handler._polyroute_cli = True  # type: ignore[attr-defined]
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"polyroute {version('polyroute')}"
    except PackageNotFoundError:
        return "polyroute (not installed)"

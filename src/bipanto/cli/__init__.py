"""Command-line interface: ``bipanto <command> ...`` (thin over the library).

Owns the argument parsing and the printed/written outputs of every command;
imports the library packages (never the other way round). One module per
command group: :mod:`.simulate` (``simulate``, ``export``, ``render``),
:mod:`.fit` (``fit``, ``loss-surface``), :mod:`.sweeps` (``multistart``,
``bootstrap``), :mod:`.diagnose`; shared converters in :mod:`.args`, the
run guard in :mod:`.run`.

Every user error ends with a one-line message on stderr and exit code 2;
nothing is written in that case.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from .args import CLIError, Parser

#: modules that add sub-commands: each has ``register(subparsers) -> {name: handler}``
#: where ``handler(args) -> exit code`` and raises :class:`CLIError` for user errors.
PLUGINS = (
    "bipanto.cli.simulate",
    "bipanto.cli.fit",
    "bipanto.cli.sweeps",
    "bipanto.cli.diagnose",
    "bipanto.importers.command",
)

#: command name -> handler, filled by :func:`build_parser`
COMMANDS: dict = {}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipanto`` command."""
    p = Parser(prog="bipanto", description="Discrete spring models of bi-pantographic sheets.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    for name in PLUGINS:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # parent package not built
            found = False
        if found:
            COMMANDS.update(importlib.import_module(name).register(sub))
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bipanto`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.version:
            from .. import __version__

            print(f"bipanto {__version__}")
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        return COMMANDS[args.command](args)
    except CLIError as err:
        print(str(err), file=sys.stderr)
        return 2
    except (ValueError, KeyError, OSError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"bipanto {getattr(args, 'command', '')}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bipanto: interrupted", file=sys.stderr)
        return 130


__all__ = ["COMMANDS", "PLUGINS", "CLIError", "build_parser", "main"]

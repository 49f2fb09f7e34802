"""Command line: ``layoutopt <command>``, one module per command in this package.

Bad input (missing file, unreadable or non-manifold mesh, a layout that is not a valid cell
complex or whose genus differs from the surface's, an invalid embedding, an out-of-range option,
a checkpoint of another run) prints one line on stderr naming the problem and exits with status
2; no traceback. Ctrl-C prints one line and exits with status 130.

Options that tune the method default to ``None`` and are passed on only when given, so the
defaults live in one place (:class:`~layoutopt.optimize.optimizer.OptimizerConfig`).

Each command module defines ``register(sub)``, which adds its parser and sets ``func``; the
command imports the library when it runs, not when the parser is built: torch and numba take a
second or two to load, which ``--help`` and argument errors should not pay.
"""

from __future__ import annotations

import argparse
import sys

from layoutopt.cli import baseline, check, correspond, evaluate, layout, optimize, quads, render
from layoutopt.errors import LayoutoptError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is one ``--help`` away)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


#: Command modules, in the order ``--help`` lists them.
COMMANDS = (check, layout, render, optimize, quads, correspond, evaluate, baseline)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="layoutopt", description="Embedding optimization of surface layouts.")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from layoutopt.threads import set_threads

        set_threads(args.threads)
        return args.func(args)
    except (LayoutoptError, OSError) as exc:
        # OSError: an unwritable output folder, a full disk, a file that is a folder...
        print(f"layoutopt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        # A run's interruption says where it stopped and how to resume; anything else just stops.
        print(f"layoutopt: {str(exc) or 'interrupted'}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

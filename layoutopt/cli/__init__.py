"""Command line: ``layoutopt <command>``, one module per command in this package.

Bad input (missing file, unreadable or non-manifold mesh, a layout that is not a valid cell
complex or whose genus differs from the surface's, an invalid embedding, an out-of-range option,
a checkpoint of another run) prints one line on stderr naming the problem and exits with status
2; no traceback. Ctrl-C and SIGTERM print one line and exit with status 130 and 143
(:mod:`layoutopt.interrupt`, installed before anything else is imported).

Options that tune the method default to ``None`` and are passed on only when given, so the
defaults live in one place (:class:`~layoutopt.optimize.optimizer.OptimizerConfig`).

Each command module defines ``register(sub)``, which adds its parser and sets ``func``; the
command imports the library when it runs, not when the parser is built: torch and numba take a
second or two to load, which ``--help`` and argument errors should not pay.
"""

from __future__ import annotations

from layoutopt import interrupt

interrupt.install()  # first: a Ctrl-C during the imports below is one line, not a traceback

import argparse  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

from layoutopt.cli import (  # noqa: E402
    baseline,
    check,
    correspond,
    evaluate,
    layout,
    optimize,
    quads,
    render,
)
from layoutopt.errors import LayoutoptError  # noqa: E402

EXIT_BAD_INPUT = 2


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
    """Run one command; its exit status: 0 done, 2 bad input, 128 + signal interrupted.

    SIGINT and SIGTERM raise :class:`~layoutopt.interrupt.Interrupted` wherever the command is
    (its ``finally`` blocks run), and once the command has returned both are ignored. Library
    warnings (numpy's overflow, ...) are held back: printed one line each after a success,
    dropped before an error, whose one line says what matters.
    """
    interrupt.install()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = _run(argv)
    if code == 0:
        for text in dict.fromkeys(one_line(str(w.message)) for w in caught):
            print(f"layoutopt: warning: {text}", file=sys.stderr)
    return code


def entry() -> None:
    """The ``layoutopt`` process: :func:`main`, then exit with its status.

    A command that failed or was interrupted has cleaned up already (its ``finally`` blocks
    ran; its outputs are whole or absent), so it exits at once, without the interpreter's
    teardown: there, objects the unwound frames still hold (libigl's AABB trees of the meshes)
    made nanobind print a "leaked instances" report after the command's one line.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    if code != 0:
        os._exit(code)
    sys.exit(code)


def one_line(text: str) -> str:
    """``text`` with its line breaks and runs of spaces collapsed: an error is one line."""
    return " ".join(text.split())


def _run(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        from layoutopt.threads import pin_threads

        pin_threads(args.threads)
        return args.func(args)
    except BaseException as exc:
        return _failure(exc)
    finally:
        interrupt.quiet_exit()


def _failure(exc: BaseException) -> int:
    """The exit status of a command that raised ``exc``, after its one line; re-raises what is
    neither an interruption nor bad input (a bug: its traceback is wanted)."""
    # First: an interruption may surface as any exception (an import inside a C extension, a
    # cleanup that fails while it unwinds).
    stop = interrupt.interruption(exc)
    if stop is not None:
        interrupt.silence_finalizers()
        # A run's interruption says where it stopped and how to resume; anything else just stops.
        print(f"layoutopt: {str(stop) or 'interrupted'}", file=sys.stderr)
        return interrupt.exit_status(stop)
    if isinstance(exc, (LayoutoptError, OSError)):
        # OSError: an unwritable output folder, a full disk, a file that is a folder...
        print(f"layoutopt: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if isinstance(exc, MemoryError):
        # What the size-estimate guard (layoutopt.limits) did not foresee.
        print(
            "layoutopt: error: out of memory; try a smaller request (--max-memory bounds the "
            "estimated ones)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    raise exc


if __name__ == "__main__":
    entry()

"""One handling of Ctrl-C and SIGTERM for every command (README, "Exit status").

SIGTERM is what ``timeout``, SLURM and every job killer send first; it is handled like Ctrl-C.
:func:`install` makes both signals raise :class:`Interrupted`, a :class:`KeyboardInterrupt`
that knows its signal, at the point the Python code is at when the signal arrives: ``finally``
blocks and ``except BaseException`` cleanups run (temporary files are removed, ``status.json``
says ``interrupted``) and the command exits with ``128 + signal`` (130 for SIGINT, 143 for
SIGTERM) after one line on stderr.

The handler is installed when the command line is imported, so a signal during the imports
that follow (torch and numba take a second) gives that one line, not a traceback
(:func:`_excepthook`); a signal that arrives inside an import is delivered again once the
import is done (an exception inside a C extension's initialization can abort the process);
after a command has returned, :func:`quiet_exit` ignores both signals, so a Ctrl-C while the
interpreter shuts down cannot print an atexit traceback.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: The signals handled, each by :func:`_raise`.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
_NAMES = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)"}


class Interrupted(KeyboardInterrupt):
    """A Ctrl-C or SIGTERM turned into an exception by :func:`install`.

    Parameters
    ----------
    signum : int
        The signal received.
    message : str, optional
        What was interrupted, for the one line the command prints (``"interrupted"`` or
        ``"terminated (SIGTERM)"`` by default).
    """

    def __init__(self, signum: int = signal.SIGINT, message: str | None = None):
        super().__init__(message or _NAMES.get(signum, f"signal {signum}"))
        self.signum = signum

    @property
    def exit_status(self) -> int:
        """``128 + signum``, as shells report a process a signal stopped."""
        return 128 + self.signum


#: Signals that arrived inside a :func:`deferred` block, and how many such blocks are open.
_held: list[int] = []
_depth = 0
#: Signals raised as :class:`Interrupted` since :func:`install`: an import in a C extension
#: (numpy's ``PyCapsule_Import``, say) turns the exception into an ``ImportError`` that does not
#: chain it, so the interruption is known by this record alone.
_raised: list[int] = []


#: Seconds after which a signal that arrived during an import is sent again.
REDELIVERY = 0.05


def _raise(signum: int, frame) -> None:
    if _depth:
        _held.append(signum)
        return
    if _importing(frame):
        # An exception raised while a C extension initializes can abort the process: torch's
        # pybind11 modules turn it into a C++ exception that ends in std::terminate ("terminate
        # called after throwing an instance of 'pybind11::error_already_set'"). So the signal
        # is sent again shortly, until it arrives outside any import.
        timer = threading.Timer(REDELIVERY, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()
        return
    _raised.append(signum)
    raise Interrupted(signum)


def _importing(frame) -> bool:
    """Whether ``frame`` runs inside an import (a module's body, called by importlib) or a
    finalizer (``__del__``, where Python prints an exception and drops it: "Exception ignored
    in ... __del__", llvmlite's at a numba compile)."""
    while frame is not None:
        code = frame.f_code
        if code.co_filename.startswith("<frozen importlib") or code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


_previous_hook = sys.excepthook


def install() -> None:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` (main thread only; a signal the
    process inherited as ignored, e.g. SIGINT of a background job, stays ignored)."""
    _raised.clear()
    for signum in SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, _raise)
    if sys.excepthook is not _excepthook:
        global _previous_hook
        _previous_hook = sys.excepthook
        sys.excepthook = _excepthook


def _excepthook(kind, value, tb) -> None:
    """A signal that arrived outside any command (during the imports): one line, its status."""
    stop = interruption(value)
    if stop is None:
        _previous_hook(kind, value, tb)
        return
    sys.stdout.flush()
    print(f"layoutopt: {stop or 'interrupted'}", file=sys.stderr, flush=True)
    # Nothing was written yet; exiting here keeps Python from printing the traceback.
    os._exit(exit_status(stop))


def interruption(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM behind ``exc``, else ``None``.

    ``exc`` itself when it is a :class:`KeyboardInterrupt`; the one it was raised from or while
    handling (numba's dispatcher reports an exception raised while a kernel calls back into
    Python as a :class:`SystemError` "returned a result with an exception set"; a cleanup may
    fail while the interruption unwinds); and when the chain is lost, as in an import inside a C
    extension, the last signal :func:`install`'s handler raised: a command stops at its first
    interruption, so whatever ends it after one is that interruption's doing.
    """
    link = exc
    while link is not None:
        if isinstance(link, KeyboardInterrupt):
            return link
        link = link.__cause__ or link.__context__
    if exc is not None and _raised:
        return Interrupted(_raised[-1])
    return None


def exit_status(exc: KeyboardInterrupt) -> int:
    """The exit status of an interruption: ``128 + signal`` (130 for a plain Ctrl-C)."""
    return exc.exit_status if isinstance(exc, Interrupted) else 128 + signal.SIGINT


def signal_of(exc: KeyboardInterrupt) -> int:
    """The signal behind an interruption (SIGINT for a plain :class:`KeyboardInterrupt`)."""
    return exc.signum if isinstance(exc, Interrupted) else signal.SIGINT


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the block (they are raised when it ends): for the few
    statements between creating a temporary file and the ``try`` that removes it.

    With :func:`install`'s handler the handler itself holds the signal back: Python runs signal
    handlers in the main thread whichever thread the kernel delivered the signal to, so a flag
    it reads defers every delivery, while a signal mask would not (it is per thread, and torch's,
    numba's or VTK's threads would take the signal the main thread blocks). Without that handler
    the main thread's mask is the best there is.
    """
    global _depth
    if signal.getsignal(signal.SIGTERM) is not _raise:
        if not hasattr(signal, "pthread_sigmask"):
            yield
            return
        old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        return
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth and _held:
            signum = _held[0]
            _held.clear()
            raise Interrupted(signum)


def silence_finalizers() -> None:
    """Drop the errors of finalizers from now on (``sys.unraisablehook``): after an
    interruption the unwound frames free objects a signal left half-built (llvmlite's
    ``ObjectRef.__del__`` of a pass builder the SIGTERM cut short raises ``AttributeError``), and
    Python would print "Exception ignored in ..." after the command's one line."""
    sys.unraisablehook = _drop


def _drop(unraisable) -> None:
    """An unraisable exception, dropped (:func:`silence_finalizers`)."""


def quiet_exit() -> None:
    """Ignore SIGINT and SIGTERM from the interpreter's shutdown on (an atexit callback that runs
    before those registered earlier, torch's and numba's among them)."""
    atexit.unregister(_ignore_signals)  # once, and after everything registered so far
    atexit.register(_ignore_signals)


def _ignore_signals() -> None:
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_IGN)

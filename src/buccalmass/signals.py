"""Interrupts (Ctrl-C, SIGTERM) as one exception, so every command stops the same way.

:func:`install_handlers` (called by :func:`buccalmass.cli.main`) makes SIGINT and
SIGTERM raise :class:`Interrupted` in the main thread.  It derives from
``BaseException`` (like ``KeyboardInterrupt``), so ``except Exception`` does not
swallow it, while ``finally`` blocks and context managers
(:func:`buccalmass.io.atomic_path`, :func:`buccalmass.io.atomic_directory`) still
remove their temporary files on the way out.  The command line turns it into one
line on standard error and exit code 130 (SIGINT) or 143 (SIGTERM), the shell's
``128 + signal number``.

Why not ``KeyboardInterrupt``: typer turns a ``KeyboardInterrupt`` raised inside a
command into a bare exit code 130 (and knows nothing of SIGTERM), which loses both
the signal and the chance to say what was kept.

A command that keeps some finished output on purpose (e.g. completed chunks of a
long sweep) catches :class:`Interrupted` and re-raises it with ``kept=``::

    try:
        ...
    except Interrupted as exc:
        raise exc.keeping(f"{n} of {total} chunks in {out}") from None
"""

from __future__ import annotations

import _imp
import contextlib
import signal
import sys
import threading
from typing import Iterator

__all__ = ["Interrupted", "install_handlers", "handlers_installed", "restore_handlers", "deferred_signals", "note_written", "acknowledge", "interruption_in", "EXIT_SIGINT", "EXIT_SIGTERM"]

EXIT_SIGINT = 128 + signal.SIGINT  # 130, the shell's convention for a process ended by SIGINT
EXIT_SIGTERM = 128 + signal.SIGTERM  # 143


class Interrupted(BaseException):
    """Raised in the main thread on SIGINT or SIGTERM (after :func:`install_handlers`).

    Attributes
    ----------
    signum : int
        The signal received.
    kept : str or None
        What the interrupted command kept on purpose (``None``: nothing written).
    """

    def __init__(self, signum: int = signal.SIGINT, kept: str | None = None) -> None:
        """An interruption by signal ``signum``.

        Parameters
        ----------
        signum : int
            The signal received (``signal.SIGINT`` or ``signal.SIGTERM``).
        kept : str, optional
            What the interrupted command kept on purpose; None when it kept nothing.
        """
        super().__init__(signum, kept)
        self.signum = int(signum)
        self.kept = kept

    @property
    def exit_code(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + self.signum

    @property
    def signal_name(self) -> str:
        """The signal's name, e.g. ``"SIGINT"``."""
        return signal.Signals(self.signum).name

    def keeping(self, kept: str) -> "Interrupted":
        """The same interruption, saying what was kept.

        Parameters
        ----------
        kept : str
            What the command kept (e.g. a folder's name).

        Returns
        -------
        Interrupted
            A new exception with the same signal number and ``kept``.
        """
        return Interrupted(self.signum, kept)

    def message(self) -> str:
        """The one line the command line prints: what was kept, else the outputs that were
        complete when the signal came (:func:`note_written`), else "nothing written".

        Returns
        -------
        str
            ``"interrupted; kept ..."`` or ``"interrupted; nothing written"``.
        """
        kept = self.kept or (", ".join(_written) if _written else None)
        return f"interrupted; {'kept ' + kept if kept else 'nothing written'}"

    def __str__(self) -> str:
        return self.message()


_received: list[int] = []
_written: list[str] = []


def note_written(path) -> None:
    """Record that ``path`` was written completely (by :func:`buccalmass.io.atomic_path` and
    :func:`buccalmass.io.atomic_directory`), so an interrupt after it says it was kept.

    Parameters
    ----------
    path : str or pathlib.Path
        The file or folder that is complete.
    """
    _written.append(str(path))


def _in_import_bookkeeping(frame) -> bool:
    """True while the interrupted code is importlib's own locking (the global import lock held,
    or the innermost frame inside ``importlib._bootstrap``).

    An exception raised there can leave an import lock taken for ever, and the next import in
    another thread (e.g. a Dask cluster starting in the background) then waits for ever: the
    command hung on Ctrl-C instead of exiting 130.  Raising in a module's own top-level code is
    safe (the import machinery releases its locks on the way out)."""
    return _imp.lock_held() or (frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"))


#: Delay [s] before trying again to raise an interruption that came during import bookkeeping.
RETRY_S = 0.005
#: Interval [s] of the watch kept on a raised interruption until the command line reports it
#: (:func:`acknowledge`): one that was lost on the way is raised again (:func:`_retry`).
WATCH_S = 0.1

_acknowledged: list[bool] = []


def _raise_interrupted(signum, frame) -> None:
    """First signal: raise :class:`Interrupted` (a few milliseconds later if it came during
    import bookkeeping, :func:`_in_import_bookkeeping`).  A second one while the command cleans
    up is ignored (so the cleanup finishes); a third ends the process at once (the signal's
    default)."""
    _received.append(signum)
    if len(_received) == 1:
        signal.setitimer(signal.ITIMER_REAL, WATCH_S, WATCH_S)  # the watch: -> _retry
        _raise_when_safe(frame)
    if len(_received) >= 3:
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)


def _raise_when_safe(frame) -> None:
    if _in_import_bookkeeping(frame):
        signal.setitimer(signal.ITIMER_REAL, RETRY_S, WATCH_S)  # -> _retry, in the main thread
        return
    if _in_numba_compile():
        return  # the watch (every WATCH_S) tries again; the compile step ends first
    raise Interrupted(_received[0])


def _in_numba_compile() -> bool:
    """True while this thread holds numba's compiler lock (it compiles, or loads from its cache).

    An exception raised inside numba's compiler can be half-handled there: a library marked
    finalized without its machine code, then "no compiled object yet for <Library ...>" (exit 1)
    or a crash at exit instead of exit 130, about one Ctrl-C in eight in the first seconds of a
    cold ``buccalmass simulate`` (before and after the batch kernels moved to threads).  The
    interruption waits for the compile step to end (on a cold start up to ~20 s for the
    closed-loop kernel), then is raised as always."""
    lock = sys.modules.get("numba.core.compiler_lock")
    return lock is not None and lock.global_compiler_lock.is_locked()


def interruption_in(exc: BaseException | None) -> "Interrupted | None":
    """The :class:`Interrupted` that ``exc`` is, or that caused it (``__cause__`` or
    ``__context__``, at any depth); ``None`` if there is none.

    A library that turns every exception into its own (``raise LibraryError(...) from exc``),
    or C code that reports a failed callback as ``SystemError``, hides an interruption inside
    another exception; the command line still reports it as the interruption it is.

    Parameters
    ----------
    exc : BaseException or None
        The exception to search.

    Returns
    -------
    Interrupted or None
        The first :class:`Interrupted` along the chain of causes.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Interrupted):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def interrupting() -> bool:
    """Whether SIGINT or SIGTERM has come in this process.

    Returns
    -------
    bool
        True once a signal was received (what follows it, e.g. a library's warning about an
        import the signal cut short, is the interruption's side effect).
    """
    return bool(_received)


def acknowledge() -> None:
    """The interruption has reached the code that reports it: end the watch (:func:`_retry`)."""
    _acknowledged.append(True)
    signal.setitimer(signal.ITIMER_REAL, 0)


def _retry(_signum, frame) -> None:
    """SIGALRM, while an interruption is on its way to the command line: raise it (again) unless
    the interrupted code is handling it now (in an ``except`` or ``finally`` block, or a context
    manager's exit, on the way out).

    Raised once, an interruption can still be lost: C code that calls back into Python and
    discards the callback's exception (numba's compiler, dictionary lookups with Python-level
    ``__eq__``) or a library's ``except BaseException: pass`` swallows it, and the command then
    ran on to the end (seen with SIGTERM during numba's first compilation; the command wrote its
    output and exited 0).  Raised again here every :data:`WATCH_S` seconds, it ends the command
    all the same."""
    if _acknowledged or len(_received) not in (1, 2):
        return
    if interruption_in(sys.exc_info()[1]) is not None:
        return  # being handled: cleanup runs, the exception goes on
    _raise_when_safe(frame)


_previous_unraisablehook = None


def _unraisable(unraisable) -> None:
    """``sys.unraisablehook``: an :class:`Interrupted` raised while Python ran a callback whose
    exceptions it cannot pass on (a garbage-collector callback such as Dask's GC diagnosis, a
    ``__del__``, a weakref callback) was swallowed there and the command went on; raise it again,
    a few milliseconds later, outside that callback.  Everything else goes to the previous hook."""
    if isinstance(unraisable.exc_value, Interrupted):
        signal.setitimer(signal.ITIMER_REAL, RETRY_S, WATCH_S)  # -> _retry
        return
    (_previous_unraisablehook or sys.__unraisablehook__)(unraisable)


def install_handlers() -> dict:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` (main thread only; else a no-op).
    Returns the previous handlers, for :func:`restore_handlers`.

    Returns
    -------
    dict
        Signal number -> previous handler (SIGINT, SIGTERM and SIGALRM); empty outside the main
        thread.
    """
    if threading.current_thread() is not threading.main_thread():
        return {}
    _received.clear()
    _written.clear()
    _acknowledged.clear()
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, _raise_interrupted)
    previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, _retry)
    global _previous_unraisablehook
    if sys.unraisablehook is not _unraisable:
        _previous_unraisablehook = sys.unraisablehook
        sys.unraisablehook = _unraisable
    return previous


def handlers_installed() -> bool:
    """True if :func:`install_handlers` is in effect (SIGINT raises :class:`Interrupted`).

    Installing again clears what was received: an entry point that installs them first
    (``python -m buccalmass``, :func:`buccalmass.__main__.run`) and then calls
    :func:`buccalmass.cli.main` must not have them installed twice, or a Ctrl-C during the
    imports in between (deferred, or swallowed by a library and due to be raised again) is
    forgotten and the command runs to the end.

    Returns
    -------
    bool
        Whether SIGINT's handler is this module's.
    """
    return signal.getsignal(signal.SIGINT) is _raise_interrupted


def restore_handlers(previous: dict) -> None:
    """Put back the handlers :func:`install_handlers` replaced.

    Parameters
    ----------
    previous : dict
        Signal number -> handler, as :func:`install_handlers` returned it.
    """
    if signal.SIGALRM in previous:
        signal.setitimer(signal.ITIMER_REAL, 0)  # a retry still armed
        if sys.unraisablehook is _unraisable:
            sys.unraisablehook = _previous_unraisablehook or sys.__unraisablehook__
    for sig, handler in previous.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM during a few renames that must not be cut in half.

    A signal that arrives inside the block is delivered when it ends.  Used by
    :func:`buccalmass.io.atomic_directory` while it moves a finished folder into place.

    Yields
    ------
    None
        Inside the block, SIGINT and SIGTERM are blocked (main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)

"""Progress bars (rich) for the ``progress(done, total)`` callback of :func:`buccalmass.solve.simulate`.

The solve layer prints nothing; the command line and ``reproduce`` pass the
callback of :func:`progress_bar`, which shows a bar on standard error once the
work has taken longer than ``delay_s`` (short runs stay quiet).  Only on a terminal:
written to a file or a pipe a bar is no help, and rich ends it with an empty line, so
that an error after it would no longer be the one line on standard error.
"""

from __future__ import annotations

import contextlib
import sys
import time
from typing import Callable, Iterator

__all__ = ["progress_bar", "is_terminal"]


@contextlib.contextmanager
def progress_bar(label: str = "simulating", delay_s: float = 2.0) -> Iterator[Callable[[int, int], None]]:
    """Yield a ``progress(done, total)`` callback drawing a rich bar after ``delay_s`` [s].

    Parameters
    ----------
    label : str
        Text before the bar.
    delay_s : float
        Time before the bar appears [s].

    Yields
    ------
    callable
        ``progress(done, total)``: ``done`` of ``total`` steps [-] are finished.  It draws
        nothing when standard error is not a terminal.
    """
    start = time.monotonic()
    state: dict = {}
    terminal = is_terminal(sys.stderr)

    def update(done: int, total: int) -> None:
        if not terminal:
            return
        if "bar" not in state:
            if time.monotonic() - start < delay_s or done >= total:
                return
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            bar = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                           console=Console(file=sys.stderr), transient=True)
            state["bar"], state["task"] = bar, bar.add_task(label, total=total)
            bar.start()
        state["bar"].update(state["task"], completed=done, total=total)

    try:
        yield update
    finally:
        if "bar" in state:
            state["bar"].stop()


def is_terminal(stream) -> bool:
    """Whether ``stream`` is an interactive terminal (a closed or odd stream is not).

    Parameters
    ----------
    stream : file-like
        The stream (e.g. ``sys.stderr``).

    Returns
    -------
    bool
        ``stream.isatty()``, False if that fails.
    """
    try:
        return bool(stream.isatty())
    except Exception:  # noqa: BLE001  closed or replaced streams
        return False

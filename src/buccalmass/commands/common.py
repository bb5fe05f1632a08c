"""What several commands check and print: ``--set``/``--params``, an output file's name, an
activation, the notice of a first run that compiles.

Light on purpose (no NumPy, no typer): :mod:`buccalmass.cli` and every command module import it.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import Iterator, List, Optional

from ..errors import InputError

__all__ = ["COMPILE_NOTICE", "activation", "check_out", "compile_notice", "parameters", "parse_set"]

#: The notice :func:`compile_notice` prints (once per process).
COMPILE_NOTICE = "buccalmass: compiling the model, first run only (about half a minute)..."
_compile_notice_shown = False


def parse_set(assignments: List[str]) -> dict:
    """The ``--set NAME=VALUE`` options as ``{name: value}`` [SI units], each name known and each
    value within its allowed range (:data:`buccalmass.params.SPECS`).

    Parameters
    ----------
    assignments : list of str
        ``NAME=VALUE`` texts, in the order given (a later one wins).

    Returns
    -------
    dict
        ``{name: value}`` [the parameter's SI unit].
    """
    from ..params import SPECS, _unknown

    changes: dict = {}
    for text in assignments:
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"--set {text!r}: expected NAME=VALUE")
        if name not in SPECS:
            raise InputError(_unknown(name, prefix="--set "))
        changes[name] = SPECS[name].check(value.strip(), where="--set ")
    return changes


def parameters(set_values: Optional[List[str]], params_file: Optional[Path]):
    """The parameters a command runs with: the defaults, then ``--params FILE``'s overrides,
    then the ``--set`` options.

    Parameters
    ----------
    set_values : list of str or None
        The ``--set NAME=VALUE`` texts [SI units].
    params_file : Path or None
        The ``--params`` JSON/TOML file of overrides.

    Returns
    -------
    buccalmass.params.Parameters
        The parameter set [SI units].
    """
    from ..params import Parameters

    params = Parameters.default()
    if params_file is not None:
        params = Parameters.from_file(params_file, params)
    return params.replace(**parse_set(set_values or []))


def check_out(path: Path, suffixes: tuple[str, ...], option: str = "--out", inputs: tuple = ()) -> None:
    """Fail now, before any work, if ``path`` cannot be the output.

    Parameters
    ----------
    path : Path
        The output file.
    suffixes : tuple of str
        Its allowed suffixes (lower case, with the dot).
    option : str
        The option that named it (for the message).
    inputs : tuple
        The command's input files (``None`` for one not given): the output must be none of them.
    """
    from ..io import check_writable

    if path.suffix.lower() not in suffixes:
        raise InputError(f"{option} {path}: use one of {', '.join(suffixes)}")
    for given in inputs:
        if given is not None and Path(given).exists() and path.exists() and path.resolve() == Path(given).resolve():
            raise InputError(f"{option} {path}: is also an input file; choose another output")
    try:
        check_writable(path)
    except InputError as exc:
        raise InputError(f"{option} {exc}") from None


def activation(text: str, option: str) -> float:
    """A muscle activation given on the command line.

    Parameters
    ----------
    text : str
        The text given.
    option : str
        The option that gave it (for the message).

    Returns
    -------
    float
        The activation, 0 to 1 [-].
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option} {text!r}: not a number (an activation between 0 and 1)") from None
    if not (0.0 <= value <= 1.0):
        raise InputError(f"{option} {text}: activation must be between 0 and 1")
    return value


@contextlib.contextmanager
def compile_notice(delay_s: float = 1.0) -> Iterator[None]:
    """Around the model's work: if the compiled model is not built yet (first run, or after a
    code change), say so on standard error, terminal or log, once the work has gone on for
    ``delay_s`` [s], and once per process.  Not at once, so that an error the work finds in its
    first moments is still the only line printed.

    Parameters
    ----------
    delay_s : float
        Time the work runs before the notice [s].

    Yields
    ------
    None
        Nothing: the block is the work.
    """
    import threading

    from ..compiled import cache_is_cold

    def notice() -> None:
        global _compile_notice_shown
        if not _compile_notice_shown:
            _compile_notice_shown = True
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)

    timer = None
    if not _compile_notice_shown and cache_is_cold():
        timer = threading.Timer(delay_s, notice)
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()

"""buccalmass.signals: SIGINT/SIGTERM as one exception, 128 + signal number, cleanup not cut short."""

import subprocess
import sys
import textwrap
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def test_second_signal_during_cleanup_is_ignored():
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {SRC!r})
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        try:
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                print("not reached")
            finally:
                os.kill(os.getpid(), signal.SIGINT)
                print("cleanup finished")
        except Interrupted as exc:
            print(exc.signal_name, exc.exit_code, exc)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300).stdout
    assert out.splitlines() == ["cleanup finished", "SIGTERM 143 interrupted; nothing written"]


def test_exit_codes_and_kept_message():
    import signal

    from buccalmass.signals import Interrupted

    assert Interrupted(signal.SIGINT).exit_code == 130  # the shell's 128 + SIGINT (2)
    assert Interrupted(signal.SIGTERM).exit_code == 143  # 128 + SIGTERM (15)
    kept = Interrupted(signal.SIGINT).keeping("3 of 8 chunks in out/")
    assert kept.message() == "interrupted; kept 3 of 8 chunks in out/" and kept.exit_code == 130


def test_main_gives_back_the_callers_handlers(capsys):
    import signal

    import pytest

    from buccalmass.cli import main

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(SystemExit):
        main(["--version"])
        raise SystemExit(0)
    assert signal.getsignal(signal.SIGINT) is before


def test_message_names_what_was_complete(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {SRC!r})
        from buccalmass.io import atomic_directory, atomic_write_text
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        try:
            with atomic_directory({str(tmp_path / "folder")!r}) as tmp:
                atomic_write_text(tmp / "inside.txt", "not an output until the folder is done")
                os.kill(os.getpid(), signal.SIGINT)
        except Interrupted as exc:
            print(exc)
        install_handlers()
        try:
            atomic_write_text({str(tmp_path / "done.csv")!r}, "complete")
            os.kill(os.getpid(), signal.SIGTERM)
        except Interrupted as exc:
            print(exc)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300).stdout
    assert out.splitlines() == ["interrupted; nothing written", f"interrupted; kept {tmp_path / 'done.csv'}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["done.csv"]


def _run_script(body: str) -> list[str]:
    script = f"import os, signal, sys, time\nsys.path.insert(0, {SRC!r})\n" + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300).stdout.splitlines()


def test_an_interrupt_during_import_locking_waits_until_it_is_safe():
    # A signal handled while the main thread is inside importlib's own lock bookkeeping is raised
    # a few ms later, once outside it (raising there could leave an import lock held for ever,
    # hanging the next import of another thread: seen as a `sweep` hung on Ctrl-C while its
    # cluster started in a thread).  Simulated with a frame whose code claims to be importlib's.
    out = _run_script("""
        from buccalmass.signals import Interrupted, install_handlers, _raise_interrupted
        install_handlers()
        fake = compile("frame = sys._getframe()", "<frozen importlib._bootstrap>", "exec")
        space = {"sys": sys}
        exec(fake, space)
        # SIGALRM (the retry, due 5 ms later) is held until "held back" is printed, so that a
        # loaded machine cannot deliver it first; held signals are delivered once unblocked
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        try:
            _raise_interrupted(signal.SIGINT, space["frame"])
            print("held back", flush=True)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGALRM})
            for _ in range(6000):  # at most a minute: the retry comes first, however slow the machine
                time.sleep(0.01)
            print("not reached")
        except Interrupted as exc:
            print("raised", exc.signal_name)
    """)
    assert out == ["held back", "raised SIGINT"]


def test_an_interrupt_during_a_numba_compile_waits_for_the_compile_step():
    # Raised inside numba's compiler, an interruption could leave a library marked finalized
    # without machine code ("no compiled object yet for <Library ...>", exit 1, or a crash at exit:
    # seen in the first seconds of a cold `simulate`).  Held while numba's compiler lock is held
    # (as by a compile), it is raised by the watch once the lock is released.
    out = _run_script("""
        from numba.core.compiler_lock import global_compiler_lock
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        try:
            with global_compiler_lock:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.5)
                print("compile step finished")
            for _ in range(6000):  # the watch raises it once the lock is free (at most a minute here)
                time.sleep(0.01)
            print("not reached")
        except Interrupted as exc:
            print("raised", exc.signal_name)
    """)
    assert out == ["compile step finished", "raised SIGINT"]


def test_an_interrupt_swallowed_by_a_callback_is_raised_again():
    # Python swallows an exception raised in a garbage-collector callback (Dask's scheduler
    # installs one), a __del__ or a weakref callback: before this, a Ctrl-C landing there printed
    # "Exception ignored ..." and the command ran on to exit 0.
    out = _run_script("""
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        class Doomed:
            def __del__(self):
                os.kill(os.getpid(), signal.SIGINT)  # handled inside __del__: the exception is swallowed
                time.sleep(0.01)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})  # the retry waits until "swallowed" is printed
        try:
            Doomed()
            print("swallowed", flush=True)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGALRM})
            for _ in range(6000):  # the retry raises it (at most a minute here)
                time.sleep(0.01)
            print("not reached")
        except Interrupted as exc:
            print("raised again", exc.exit_code)
    """)
    assert out == ["swallowed", "raised again 130"]


def test_an_interrupt_swallowed_by_library_code_is_raised_again():
    # Raised once, an interruption can still be discarded on its way out (a library's `except
    # BaseException: pass`, C code dropping a callback's exception): before the watch, SIGTERM
    # during numba's first compilation was lost that way and `simulate` ran on to write its output
    # and exit 0 (seen in CI as test_cli_interrupts failing).  The watch raises it again.
    out = _run_script("""
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})  # the watch waits until "swallowed" is printed
        try:
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.01)
            except BaseException:
                pass  # a library swallows it
            print("swallowed", flush=True)
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGALRM})
            start = time.monotonic()
            while time.monotonic() - start < 60:  # the command's work goes on, until the watch raises it
                sum(range(1000))
            print("not reached")
        except Interrupted as exc:
            print("raised again", exc.exit_code)
    """)
    assert out == ["swallowed", "raised again 143"]


def test_an_interrupt_swallowed_before_the_command_line_starts_is_not_forgotten():
    # `python -m buccalmass` installs the handlers before its imports (__main__.run), then calls
    # cli.main: a Ctrl-C in between that a library swallowed is raised again by the watch, and
    # cli.main must not install the handlers a second time (which cleared it: the command then
    # ran to the end and exited 0; seen with Ctrl-C at 0.4-0.5 s into a sweep, 2 runs in 45)
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        sys.path.insert(0, {SRC!r})
        import buccalmass.cli
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10000): pass
        except BaseException:  # a library's bare except
            pass
        sys.argv = ["buccalmass", "params"]
        buccalmass.cli.main()  # exits 130 if the watch raises it in here
        try:
            for _ in range(6000):  # else it is raised here, by the watch (at most a minute here)
                time.sleep(0.01)
        except Interrupted:
            sys.exit(3)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert r.returncode in (130, 3), r.stderr
    assert r.returncode == 3 or r.stderr.strip() == "buccalmass: interrupted; nothing written"


def test_cleanup_of_an_interruption_is_not_cut_short_by_the_watch():
    # While the interruption is being handled (an except or finally block on its way out), the
    # watch leaves it alone: a 0.5-s cleanup (5 watch intervals) finishes.
    out = _run_script("""
        from buccalmass.signals import Interrupted, install_handlers
        install_handlers()
        try:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)
            finally:
                start = time.monotonic()
                while time.monotonic() - start < 0.5:
                    sum(range(1000))
                print("cleanup finished")
        except Interrupted as exc:
            print("reported", exc.exit_code)
    """)
    assert out == ["cleanup finished", "reported 130"]


def test_an_interrupt_wrapped_in_another_exception_is_reported_as_the_interrupt(monkeypatch, capsys):
    # e.g. a library's `raise LibraryError(...) from exc`, or SystemError from C code whose Python
    # callback was interrupted: the command line still says "interrupted" and exits 143, not
    # "internal error" and 1 (what CI saw once from a SIGTERM during numba's first compilation).
    import signal

    import pytest

    from buccalmass import params
    from buccalmass.cli import main
    from buccalmass.signals import Interrupted, interruption_in

    def wrapped(*_args, **_kwargs):
        try:
            raise Interrupted(signal.SIGTERM)
        except Interrupted as exc:
            raise RuntimeError("a library's own error") from exc

    monkeypatch.setattr(params.Parameters, "default", wrapped)
    with pytest.raises(SystemExit) as stop:
        main(["params", "--json"])
    assert stop.value.code == 143
    assert capsys.readouterr().err == "buccalmass: interrupted; nothing written\n"
    plain = ValueError("not an interruption")
    plain.__context__ = KeyError("nor this")
    assert interruption_in(plain) is None


def test_no_library_warning_after_an_interruption(monkeypatch, capsys):
    # A signal that cuts a library's import short can make the library warn (matplotlib:
    # "Unable to import Axes3D"); the command's one line is then the interruption's.
    import warnings

    from buccalmass import signals
    from buccalmass.cli import _one_line_warnings

    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)
    _one_line_warnings()
    warnings.warn("before the signal")
    monkeypatch.setattr(signals, "_received", [15])
    warnings.warn("after the signal")
    err = capsys.readouterr().err
    assert "before the signal" in err and "after the signal" not in err

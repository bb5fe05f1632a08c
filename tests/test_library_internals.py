"""The few private names of other libraries the package still relies on, one test each.

Each fails loudly when its library changes, instead of the package going silently wrong;
docs/performance.md ("Private interfaces") says what each buys.  Also the public
replacements of those that were removed (the fork server's mark and its process id).
"""

import importlib
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")
ENV = {**os.environ, "PYTHONPATH": SRC}


def test_imports_lock_is_queried_by_imp_lock_held():
    """signals._in_import_bookkeeping: CPython's ``_imp.lock_held`` answers False outside an import."""
    import _imp

    assert _imp.lock_held() is False


def test_importlib_frames_are_named_frozen_importlib():
    """signals._in_import_bookkeeping recognises importlib's frames by their file name."""
    import importlib._bootstrap as bootstrap

    assert bootstrap._find_and_load.__code__.co_filename.startswith("<frozen importlib")


def test_numba_compiler_lock_says_when_it_is_held():
    """signals._in_numba_compile: numba's global compiler lock and its is_locked()."""
    from numba.core.compiler_lock import global_compiler_lock

    from buccalmass.signals import _in_numba_compile

    assert not _in_numba_compile()
    with global_compiler_lock:
        assert global_compiler_lock.is_locked() and _in_numba_compile()
    assert not _in_numba_compile()


def test_dask_reads_its_fork_server_preload_flag():
    """sweeps.cluster._skip_dask_preload_list sets the flag distributed.utils.get_mp_context reads."""
    import distributed.utils

    assert hasattr(distributed.utils, "_forkserver_preload_set")
    assert "_forkserver_preload_set" in inspect.getsource(distributed.utils.get_mp_context)


def test_unraisable_interruption_is_raised_again():
    """signals._unraisable: an Interrupted swallowed by a __del__ comes back as the interruption (sys.unraisablehook is public)."""
    script = (
        "import os, signal, time\n"
        "from buccalmass.signals import Interrupted, install_handlers\n"
        "install_handlers()\n"
        "class A:\n"
        "    def __del__(self):\n"
        "        os.kill(os.getpid(), signal.SIGTERM)  # its handler raises Interrupted here, inside __del__\n"
        "try:\n"
        "    A()\n"
        "    for _ in range(1000):\n"
        "        time.sleep(0.01)\n"
        "    print('lost')\n"
        "except Interrupted as exc:\n"
        "    print('raised', exc.signum)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], env=ENV, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == f"raised {int(__import__('signal').SIGTERM)}", out.stderr


def test_fork_server_mark_is_ignored_in_other_processes():
    """sweeps.forkserver knows the fork server by an environment mark naming its parent; another
    process (a wrong parent) neither warms the engine up nor keeps the mark."""
    script = (
        "import os\n"
        "os.environ['BUCCALMASS_FORK_SERVER'] = '1'\n"
        "import buccalmass.sweeps.forkserver as f\n"
        "print('BUCCALMASS_FORK_SERVER' in os.environ, os.environ.get('NUMBA_THREADING_LAYER'), 'numba' in __import__('sys').modules)\n"
    )
    env = {k: v for k, v in ENV.items() if k != "NUMBA_THREADING_LAYER"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["False", "None", "False"], out.stderr


@pytest.mark.slow
def test_fork_server_is_found_and_stopped_when_unused():
    """sweeps.cluster records the fork server's pid through psutil (no private multiprocessing
    name) and ends it at exit when no cluster used it."""
    script = (
        "import buccalmass, psutil\n"
        "from buccalmass.sweeps import cluster\n"
        "cluster.start_fork_server()\n"
        "(pid,) = cluster._fork_server_pids\n"
        "print(pid, 'forkserver' in ' '.join(psutil.Process(pid).cmdline()))\n"
        "cluster._stop_unused_fork_server()\n"
        "print(psutil.pid_exists(pid))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], env=ENV, capture_output=True, text=True, timeout=300)
    lines = out.stdout.split()
    assert lines[1:] == ["True", "False"], out.stderr


def test_no_private_names_removed_here_come_back():
    """The private names replaced by public ones stay out of src/."""
    root = Path(SRC) / "buccalmass"
    text = "\n".join(p.read_text(encoding="utf-8") for p in root.rglob("*.py"))
    for name in ("_forkserver_pid", "sys._getframe"):
        assert name not in text, name

"""Shared fixtures: default parameters and the reference runs, computed once per session."""

import numpy as np
import pytest

from buccalmass.params import Parameters


@pytest.fixture(scope="session")
def params():
    return Parameters.default()


@pytest.fixture(scope="session")
def dynamic_runs(params):
    """The four protocols of the paper (analysis.protocols), full form, cross-checked."""
    from buccalmass.analysis.protocols import dynamic_checks

    return dynamic_checks(params)


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory, params, dynamic_runs):
    """``buccalmass reproduce`` once per session: (output folder, summary); reused by the
    tests of the report and of its parts (Fig 6's behaviour set and sensitivity table).

    Its Figs 4-5 step runs the same four protocols as :func:`dynamic_runs` (the default
    parameters, full form): it is handed that session result instead of solving them a
    second time; any other call goes to the real function."""
    from buccalmass.analysis import protocols
    from buccalmass.reproduce import run_reproduction

    real = protocols.dynamic_checks

    def shared(p=None, form="full"):
        same = form == "full" and np.array_equal((p or params).values, params.values)
        return dynamic_runs if same else real(p, form)

    out = tmp_path_factory.mktemp("reproduce")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(protocols, "dynamic_checks", shared)
        return out, run_reproduction(out, progress=False)


def _seconds_key(config) -> str:
    """Where the seconds each test file took are kept (pytest's cache, .pytest_cache/), one
    record per marker selection (the default run's ``not slow``, ...)."""
    return f"buccalmass/file_seconds/{config.option.markexpr or 'all'}"


def _group(item) -> str:
    return item.get_closest_marker("xdist_group").args[0]


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``): the tests of one file run on one worker, so a
    module's fixtures are computed once; files that share the session's reproduction are one
    group (``pytestmark = pytest.mark.xdist_group("reproduction")``).

    The groups are queued longest first, by the seconds their files took in the last whole
    run of the same selection (pytest's cache; ``--no-loadscope-reorder`` keeps this order):
    each worker takes the next group when it is done, so the longest group starts first and
    the short ones fill the end (longest-processing-time order).  Without a record (a new
    clone, ``-p no:cacheprovider``), and in one process (``-n 0``), the tests keep the order
    of collection."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))
    seconds = getattr(config, "workerinput", {}).get(FILE_SECONDS, {})  # -n 0: none
    weight: dict[str, float] = {}
    for group, path in {(_group(item), item.nodeid.partition("::")[0]) for item in items}:
        weight[group] = weight.get(group, 0.0) + float(seconds.get(path, 0.0))
    items.sort(key=lambda item: -weight[_group(item)])  # stable: equal weights keep the order of collection


#: The key under which the controller hands the record to its workers (all get the same order).
FILE_SECONDS = "buccalmass_file_seconds"


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """In the controller, for each worker it starts: the record, read once, so every worker
    collects the tests in the same order (xdist requires it)."""
    config = node.config
    if not hasattr(config, "_buccalmass_file_seconds"):
        cache = getattr(config, "cache", None)
        config._buccalmass_file_seconds = cache.get(_seconds_key(config), {}) if cache is not None else {}
    node.workerinput[FILE_SECONDS] = config._buccalmass_file_seconds


_measured: dict[str, float] = {}


def pytest_runtest_logreport(report):
    """Each test's phases [s], added to its file's."""
    path = report.nodeid.partition("::")[0]
    _measured[path] = _measured.get(path, 0.0) + report.duration


def pytest_sessionfinish(session, exitstatus):
    """The controller (or the one process of ``-n 0``) records the files' seconds of a whole,
    passing run: not those of one file or of ``-k`` (that would put the rest last)."""
    config = session.config
    cache = getattr(config, "cache", None)
    whole = config.args_source == pytest.Config.ArgsSource.TESTPATHS and not config.option.keyword
    if cache is not None and _measured and whole and exitstatus == 0 and not hasattr(config, "workerinput"):
        cache.set(_seconds_key(config), {path: round(s, 2) for path, s in sorted(_measured.items())})


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """One garbage collection, then ``gc.freeze()``, before pytest's own cleanup runs five full
    collections (its check for exceptions raised in ``__del__``): with numba, SciPy and Dask
    loaded each took about 0.25 s per process; after the freeze they walk almost nothing.  What
    this first collection frees still goes through pytest's hook, so such exceptions are still
    reported (docs/performance.md, "The test suite")."""
    import gc

    gc.collect()
    gc.freeze()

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


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``--dist loadgroup``): the tests of one file run on one worker, so a
    module's fixtures are computed once; files that share the session's reproduction are one
    group (``pytestmark = pytest.mark.xdist_group("reproduction")``)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))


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

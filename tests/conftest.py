"""Shared fixtures; tolerances are in `twip.verify.tolerances`, helpers in `tests.support`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp

from tests.readme import TEST_COMMAND, commands
from tests.support import TABLE_1, copy_checkout, numpy_function, short_scenarios, user_environment, write_params
from twip.codegen.generate import DEFAULT_OUT_DIR
from twip.derivation import load_model
from twip.derivation.cache import default_cache_dir
from twip.derivation.symbols import PARAMETERS, STATE, TORQUES
from twip.params import DEFAULT_PARAMS_PATH, load_params


@pytest.fixture(scope="session")
def params():
    return load_params(DEFAULT_PARAMS_PATH)


@pytest.fixture(scope="session")
def table_1_params(tmp_path_factory):
    """The paper's Table 1 values, whatever the shipped file holds now."""
    return load_params(write_params(tmp_path_factory.mktemp("table1") / "twip.toml", **TABLE_1))


@pytest.fixture(scope="session", params=["derived", "paper"])
def model_name(request):
    return request.param


@pytest.fixture(scope="session")
def models():
    return {name: load_model(name) for name in ("derived", "paper")}


@pytest.fixture(scope="session")
def lambdified(models):
    """SymPy lambdify of each model's xdot, f, g and M_bar: f(state, torques, p)."""
    def make(expr):
        return numpy_function((sp.Matrix(STATE), sp.Matrix(TORQUES), sp.Matrix(PARAMETERS)), expr, cse=False)
    return {name: {key: make(model[key]) for key in ("xdot", "f", "g", "M_bar")}
            for name, model in models.items()}


@pytest.fixture(scope="session")
def committed_generated() -> Path:
    return DEFAULT_OUT_DIR


@pytest.fixture(scope="session")
def host_build() -> Path:
    """The checkout's build/host, where `make` and twip's commands compile the generated C: a
    library is named by the digest of its sources, flags and compiler, and reused only when this
    user's build signed it (`compile_shared`), so what `make`, an earlier session or the other
    worker compiled is not compiled again (one worker compiles while the other waits)."""
    folder = DEFAULT_OUT_DIR.parent / "build" / "host"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def loop_runner(host_build):
    """The vehicle's loop (firmware/src/twip_loop.c) on the host, derived model, in build/host."""
    from twip.simulation.loop.loop_run import LoopRunner
    return LoopRunner("derived", host_build)


@pytest.fixture(scope="session")
def experiment_settings():
    """params/experiment.toml as shipped."""
    from twip.params.experiment import load_experiment
    return load_experiment()


@pytest.fixture
def generated_copy(tmp_path) -> Path:
    """A writable copy of the committed generated/ folder."""
    target = tmp_path / "generated"
    shutil.copytree(DEFAULT_OUT_DIR, target, ignore=shutil.ignore_patterns("__pycache__"))
    return target


@pytest.fixture(scope="session")
def readme_checkout(tmp_path_factory, models, host_build):
    """A copy of the checkout where every shell command of the README has run, in order, and
    their results by command. ``PYTHON`` names this interpreter and ``SCENARIOS`` a shortened
    scenario file (see tests/test_readme.py); ``make test`` is this suite and is not run again."""
    copy = copy_checkout(tmp_path_factory.mktemp("readme") / "checkout", default_cache_dir(), host_build)
    env = user_environment(PYTHON=sys.executable, SCENARIOS=str(short_scenarios(copy / "build" / "short.toml")))
    results = {}
    for command in commands():
        if command != TEST_COMMAND:
            results[command] = subprocess.run(["bash", "-c", command], cwd=copy, env=env, capture_output=True,
                                              text=True)
    return copy, results


#: Fixtures of the end-to-end tier: a checkout copy where the README's commands ran (`make`, `make
#: paper`, ...), `twip experiment` on shortened runs, and the firmware built by make (the Arm and
#: sanitized host builds, tests/firmware_build.py). A test that uses one is marked slow.
SLOW_FIXTURES = ("readme_checkout", "pipeline", "firmware")


def pytest_configure(config):
    """One BLAS thread per process. `make test` already runs a worker per core, and OpenBLAS's own
    threads on top of them spin on the same cores. Set in the controller before it starts the
    workers, which inherit the environment before they load NumPy."""
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (`make test`), keep each module on one worker, so that its module-scoped
    fixtures (lambdified laws, compiled libraries) are built once; modules that share the README's
    checkout name their group themselves. A test using an end-to-end fixture (`SLOW_FIXTURES`) is
    of the slow tier (`make test-slow`)."""
    for item in items:
        if not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
        if set(SLOW_FIXTURES) & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)

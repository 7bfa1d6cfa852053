"""Shared fixtures; tolerances are in `twip.verify.tolerances`, helpers in `tests.support`."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import sympy as sp

from tests.support import TABLE_1, write_params
from twip.codegen.generate import DEFAULT_OUT_DIR
from twip.derivation import load_model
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
        return sp.lambdify((sp.Matrix(STATE), sp.Matrix(TORQUES), sp.Matrix(PARAMETERS)),
                           expr, modules="numpy", cse=False)
    return {name: {key: make(model[key]) for key in ("xdot", "f", "g", "M_bar")}
            for name, model in models.items()}


@pytest.fixture(scope="session")
def committed_generated() -> Path:
    return DEFAULT_OUT_DIR


@pytest.fixture(scope="session")
def host_build(tmp_path_factory) -> Path:
    """One folder of compiled generated C for the session: `compile_shared` reuses a library
    compiled from the same bytes, so each file is compiled once."""
    return tmp_path_factory.mktemp("host")


@pytest.fixture
def generated_copy(tmp_path) -> Path:
    """A writable copy of the committed generated/ folder."""
    target = tmp_path / "generated"
    shutil.copytree(DEFAULT_OUT_DIR, target, ignore=shutil.ignore_patterns("__pycache__"))
    return target

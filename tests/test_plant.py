"""The public API: `twip.load_plant`."""

from __future__ import annotations

import numpy as np
import pytest

import twip
from tests.support import DOUBLE_RTOL, SEEDS, random_point, relative_error, write_params
from twip.params import ParamsError


@pytest.mark.parametrize("seed", SEEDS)
def test_xdot_matches_the_derivation(model_name, seed, lambdified, params):
    plant = twip.load_plant(model=model_name)
    state, torques = random_point(seed)
    value = plant.xdot(state, torques)
    assert value.shape == (8,)
    assert relative_error(value, np.ravel(lambdified[model_name]["xdot"](state, torques, params.vector()))) \
        <= DOUBLE_RTOL


def test_other_parameter_file_is_honoured(tmp_path, lambdified):
    path = write_params(tmp_path / "heavy.toml", m=5.0, l=0.2)
    plant = twip.load_plant(path)
    assert plant.p[2] == 5.0 and plant.p[4] == 0.2
    state, torques = random_point(0)
    expected = np.ravel(lambdified["derived"]["xdot"](state, torques, plant.p))
    assert relative_error(plant.xdot(state, torques), expected) <= DOUBLE_RTOL
    nominal = twip.load_plant().xdot(state, torques)
    assert relative_error(plant.xdot(state, torques), nominal) > 1e-2


def test_mass_can_step_mid_run():
    plant = twip.load_plant()
    state, torques = random_point(1)
    before = plant.xdot(state, torques)
    plant.p[2] = 5.0
    assert not np.allclose(plant.xdot(state, torques), before)


def test_models_differ_and_batch():
    state, torques = random_point(2)
    derived, paper = twip.load_plant(), twip.load_plant(model="paper")
    assert relative_error(paper.xdot(state, torques), derived.xdot(state, torques)) > 1e-3
    batch = np.stack([random_point(s)[0] for s in SEEDS], axis=1)
    values = derived.xdot(batch, np.zeros((2, len(SEEDS))))
    assert values.shape == (8, len(SEEDS))
    assert np.allclose(values[:, 0], derived.xdot(batch[:, 0], np.zeros(2)))


def test_shapes_of_the_other_functions():
    plant = twip.load_plant()
    state, torques = random_point(3)
    f, g = plant.fg(state)
    assert f.shape == (3,) and g.shape == (3,)
    assert plant.mass_matrix(state).shape == (3, 3)
    A, B = plant.linearization(state, torques)
    assert A.shape == (8, 8) and B.shape == (8, 2)


def test_bad_arguments():
    with pytest.raises(ValueError, match="model 'nonsense': expected one of derived, paper"):
        twip.load_plant(model="nonsense")
    with pytest.raises(ParamsError, match="cannot read"):
        twip.load_plant("/nonexistent/twip.toml")
    with pytest.raises(ValueError, match=r"x: expected shape \(8, \.\.\.\)"):
        twip.load_plant().xdot(np.zeros(7), np.zeros(2))

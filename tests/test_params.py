"""The parameter file: Table 1 values, and one clear line for every kind of bad input."""

from __future__ import annotations

import pytest

from tests.support import TABLE_1, write_params
from twip.params import DEFAULT_PARAMS_PATH, PARAMETER_NAMES, ParamsError, load_params


def test_shipped_file_is_valid():
    params = load_params()
    assert params.path == DEFAULT_PARAMS_PATH
    assert list(params.values) == list(PARAMETER_NAMES)
    assert len(params.sha256) == 64


def test_values_come_in_the_order_of_the_parameter_vector(table_1_params):
    assert table_1_params.values == TABLE_1
    assert table_1_params.vector() == [TABLE_1[name] for name in PARAMETER_NAMES]


@pytest.mark.parametrize("changes, key, expected", [
    ({"mu": 0.5}, "mu", "unknown parameter"),
    ({"m": None}, "m", "missing"),
    ({"m": '"two"'}, "m", "expected a positive finite number in [0.001, 1000] kg (a toy to a car), got str"),
    ({"m": "true"}, "m", "expected a positive finite number in [0.001, 1000] kg (a toy to a car), got bool"),
    ({"r": "nan"}, "r", "expected a positive finite number in [0.001, 2] m"),
    ({"l": "inf"}, "l", "expected a positive finite number in [0.0001, 10] m"),
    ({"J_W": "0"}, "J_W", "expected a positive finite number in [1e-12, 1000] kg m^2"),
    ({"D": "-0.17"}, "D", "expected a positive finite number in [0.001, 10] m (a toy to a 10 m carrier), got -0.17"),
])
def test_invalid_entry_names_file_and_key(tmp_path, changes, key, expected):
    path = tmp_path / "bad.toml"
    if "mu" in changes:
        path.write_text(DEFAULT_PARAMS_PATH.read_text() + "mu = 0.5\n")
    else:
        write_params(path, **changes)
    with pytest.raises(ParamsError) as caught:
        load_params(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: key '{key}': ")
    assert expected in message


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ParamsError, match="cannot read parameter file"):
        load_params(tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("m = = 2\n")
    with pytest.raises(ParamsError, match=r"broken\.toml: not valid TOML"):
        load_params(broken)


def test_integers_are_accepted_as_floats(tmp_path):
    params = load_params(write_params(tmp_path / "int.toml", m=3))
    assert params.values["m"] == 3.0 and isinstance(params.values["m"], float)

"""Fuzz the three TOML loaders from the shipped files: a valid result or one line naming the bad key.

Each example mutates the parsed shipped file once (drop a key or list element, give a value another
type, add an unknown key), writes it back as TOML and loads it. The outcome must be a settings object
or a `ParamsError` of one line that starts with the file path and names, as ``key '<dotted key>'``,
the mutated location (the list, for a list element) or a key inside it (when it became a table). Corrupted
bytes of the shipped files must give a valid result or a one-line `ParamsError` too.
"""

from __future__ import annotations

import json
import math
import re
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twip.params import DEFAULT_PARAMS_PATH, ParamsError, load_params
from twip.params.control import DEFAULT_CONTROL_PATH, load_control
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH, load_scenarios
from twip.params.sensors import load_sensors

#: Examples per loader and random fuzz test; with the sweep the whole file takes about 3 s of CPU.
EXAMPLES = 60
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None)

#: name -> (loader, shipped file, tables whose keys are names the user picks, so one more or less is valid).
def _scenarios_and_sensors(path):
    """Both readers of scenarios.toml: the study's (which skips [sensors]) and the sensors'."""
    return load_scenarios(path), load_sensors(path)


LOADERS = {
    "params": (load_params, DEFAULT_PARAMS_PATH, ()),
    "control": (load_control, DEFAULT_CONTROL_PATH, ()),
    "scenarios": (_scenarios_and_sensors, DEFAULT_SCENARIOS_PATH, (("trajectory",), ("inner_study", "cases"))),
}

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


# A TOML writer for what tomllib reads back from the shipped files: every table is written inline.

def _toml_string(text: str) -> str:
    escaped = (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else "\\" + c if c in '"\\' else c
               for c in text)
    return '"' + "".join(escaped) + '"'


def _toml_key(name: str) -> str:
    return name if _BARE_KEY.fullmatch(name) else _toml_string(name)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _toml(document: dict) -> str:
    return "".join(f"{_toml_key(key)} = {_toml_value(value)}\n" for key, value in document.items())


# Locations in a document are tuples of table keys (str) and list indices (int).

def _locations(value, where=()):
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        yield where + (key,)
        yield from _locations(item, where + (key,))


def _tables(value, where=()):
    if isinstance(value, dict):
        yield where
        for key, item in value.items():
            yield from _tables(item, where + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _tables(item, where + (index,))


def _at(document, where):
    for key in where:
        document = document[key]
    return document


def _dotted(where) -> str:
    """The key a message names for `where`, up to the first list index; a key that is not bare is
    written quoted, with JSON's escapes, so that the message stays one line of ASCII."""
    parts = []
    for key in where:
        if isinstance(key, int):
            break
        parts.append(key if _BARE_KEY.fullmatch(key) else json.dumps(key))
    return ".".join(parts)


def _kind(value) -> str:
    return "table" if isinstance(value, dict) else type(value).__name__


_scalars = st.one_of(
    st.text(max_size=6), st.booleans(),
    st.sampled_from([0, -1, 1, 3, 2**63 - 1, -2**63, 10**400]), st.integers(-2**63, 2**63 - 1),  # 10**400: no float
    st.sampled_from([0.0, -0.0, -1.0, 0.5, math.nan, math.inf, -math.inf]), st.floats(),
)
_values = st.one_of(_scalars, st.lists(_scalars, max_size=4), st.just({}))
_names = st.one_of(st.from_regex(r"[a-z_][a-z0-9_]{0,6}", fullmatch=True), st.text(min_size=1, max_size=5))


@st.composite
def _mutations(draw, document: dict):
    """(mutated document, its kind, the location mutated)."""
    kind = draw(st.sampled_from(["drop", "retype", "add"]))
    mutated = json.loads(json.dumps(document))   # a deep copy (the shipped files hold no non-JSON values)
    if kind == "add":
        where = draw(st.sampled_from(list(_tables(document))))
        table = _at(mutated, where)
        name = draw(_names.filter(lambda n: n not in table))
        table[name] = draw(_values)
        return mutated, kind, where + (name,)
    where = draw(st.sampled_from(list(_locations(document))))
    parent, key = _at(mutated, where[:-1]), where[-1]
    if kind == "drop":
        del parent[key]
    else:
        old = _kind(parent[key])
        parent[key] = draw(_values.filter(lambda value: _kind(value) != old))
    return mutated, kind, where


def _assert_one_line(message: str, path) -> None:
    assert len(message.splitlines()) == 1 and "\n" not in message, message
    assert message.startswith(f"{path}: "), message


def _assert_names(message: str, path, where) -> None:
    """The message names `where` (the list, for a list element) or a key inside it."""
    head = f"{path}: key '{_dotted(where)}"
    assert message.startswith(f"{head}'") or message.startswith(f"{head}."), (message, where)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _check(name: str, path, mutated: dict, kind: str, where: tuple) -> None:
    """Load `mutated` from `path`: valid, or one line naming `where`."""
    load, _, open_tables = LOADERS[name]
    path.write_text(_toml(mutated))
    try:
        load(path)
    except ParamsError as exc:
        _assert_one_line(str(exc), path)
        _assert_names(str(exc), path, where)
    else:
        # only a retyped value (an int for a float) or one entry more or less of an open table can be valid
        assert kind == "retype" or where[:-1] in open_tables, (kind, where)


@pytest.mark.parametrize("name", list(LOADERS))
@FUZZ
@given(data=st.data())
def test_one_mutation_is_valid_or_one_line_naming_its_key(fuzz_dir, name, data):
    shipped = LOADERS[name][1]
    mutated, kind, where = data.draw(_mutations(tomllib.loads(shipped.read_text())))
    _check(name, fuzz_dir / f"fuzz_{shipped.name}", mutated, kind, where)


@pytest.mark.parametrize("name", list(LOADERS))
def test_every_location_dropped_or_retyped(fuzz_dir, name):
    """Each location once: dropped, made an integer (a string where it was one), made an empty table.

    The random mutations above reach a given one of the ~150 locations of a file only now and then."""
    shipped = LOADERS[name][1]
    document = tomllib.loads(shipped.read_text())
    for where in _locations(document):
        old = _at(document, where)
        for kind, value in [("drop", None), ("retype", "x" if _kind(old) == "int" else 5), ("retype", {})]:
            if _kind(value) == _kind(old):
                continue
            mutated = json.loads(json.dumps(document))
            parent = _at(mutated, where[:-1])
            if kind == "drop":
                del parent[where[-1]]
            else:
                parent[where[-1]] = value
            _check(name, fuzz_dir / f"sweep_{shipped.name}", mutated, kind, where)


@pytest.mark.parametrize("name", list(LOADERS))
@FUZZ
@given(data=st.data())
def test_corrupted_bytes_are_valid_or_one_line(fuzz_dir, name, data):
    load, shipped, _ = LOADERS[name]
    raw = bytearray(shipped.read_bytes())
    for _ in range(data.draw(st.integers(1, 3))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    path = fuzz_dir / f"corrupt_{shipped.name}"
    path.write_bytes(bytes(raw))
    try:
        load(path)
    except ParamsError as exc:
        _assert_one_line(str(exc), path)


@pytest.mark.parametrize("name", list(LOADERS))
def test_the_writer_round_trips_the_shipped_files(tmp_path, name):
    load, shipped, _ = LOADERS[name]
    document = tomllib.loads(shipped.read_text())
    assert tomllib.loads(_toml(document)) == document
    path = tmp_path / shipped.name
    path.write_text(_toml(document))
    load(path)

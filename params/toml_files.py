"""Reading a settings or parameter file: its bytes and its TOML table, or one line naming what is wrong."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path


class ParamsError(ValueError):
    """A parameter file is missing, unreadable or holds an invalid entry."""


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(name: str) -> str:
    """A key as messages write it: bare when TOML allows, else quoted with escapes, so it stays one line.

    Parameters
    ----------
    name : str
        One key of a TOML table.

    Returns
    -------
    str
    """
    return name if _BARE_KEY.fullmatch(name) else json.dumps(name)


def read_toml(path: Path, what: str) -> tuple[bytes, dict]:
    """The bytes and the parsed table of a TOML file; a `ParamsError` naming the file otherwise."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read {what}: {exc.strerror}") from None
    try:
        return raw, tomllib.loads(raw.decode("utf-8"))
    except ValueError as exc:   # a decoding or TOML error, or an integer of more digits than Python converts
        raise ParamsError(f"{path}: not valid TOML: {exc}") from None

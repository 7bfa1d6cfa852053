"""Load and validate a parameter file.

A parameter file is TOML with exactly the keys of `PARAMETER_NAMES`, each a positive finite number.
Anything else is a `ParamsError` whose one-line message names the file, the key and what was
expected, so that the CLI can print it and exit with status 2 before writing anything.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

DEFAULT_PARAMS_PATH = Path(__file__).with_name("twip.toml")

#: Table 1 of the paper, in the order of the run-time parameter vector `p` of the generated code.
PARAMETER_NAMES: tuple[str, ...] = ("g", "M_W", "m", "r", "l", "J_W", "J_theta", "J_delta", "D")


class ParamsError(ValueError):
    """A parameter file is missing, unreadable or holds an invalid entry."""


@dataclass(frozen=True)
class PhysicalParams:
    """Validated parameter values and where they came from.

    Attributes
    ----------
    values : dict of str to float
        One value per name in `PARAMETER_NAMES`, SI units.
    path : Path
        The file they were read from.
    sha256 : str
        Hex digest of the file's bytes; generated files record it in their banner.
    """

    values: dict[str, float]
    path: Path
    sha256: str

    def vector(self) -> list[float]:
        """Values in the order of `PARAMETER_NAMES` (the generated code's `p`)."""
        return [self.values[name] for name in PARAMETER_NAMES]


def read_toml(path: Path, what: str) -> tuple[bytes, dict]:
    """The bytes and the parsed table of a TOML file; a `ParamsError` naming the file otherwise."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read {what}: {exc.strerror}") from None
    try:
        return raw, tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParamsError(f"{path}: not valid TOML: {exc}") from None


def load_params(path: str | Path | None = None) -> PhysicalParams:
    """Read and validate a parameter file.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the shipped ``params/twip.toml``.

    Returns
    -------
    PhysicalParams

    Raises
    ------
    ParamsError
        On a missing file, a TOML syntax error, an unknown or missing key, a value that is not a
        number, or one that is not finite and positive.
    """
    path = Path(path) if path is not None else DEFAULT_PARAMS_PATH
    raw, table = read_toml(path, "parameter file")

    expected = ", ".join(PARAMETER_NAMES)
    for key in table:
        if key not in PARAMETER_NAMES:
            raise ParamsError(f"{path}: key '{key}': unknown parameter; expected only {expected}")
    values: dict[str, float] = {}
    for key in PARAMETER_NAMES:
        if key not in table:
            raise ParamsError(f"{path}: key '{key}': missing; expected a positive number")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamsError(
                f"{path}: key '{key}': expected a positive number, got {type(value).__name__} {value!r}"
            )
        if not math.isfinite(value) or value <= 0:
            raise ParamsError(f"{path}: key '{key}': expected a positive finite number, got {value!r}")
        values[key] = float(value)
    return PhysicalParams(values=values, path=path, sha256=hashlib.sha256(raw).hexdigest())

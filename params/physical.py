"""Load and validate a parameter file.

A parameter file is TOML with exactly the keys of `PARAMETER_NAMES`, each a positive finite number.
Anything else is a `ParamsError` whose one-line message names the file, the key and what was
expected, so that the CLI can print it and exit with status 2 before writing anything.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

from .names import PARAMETER_NAMES
from .toml_files import ParamsError, read_toml, toml_key

DEFAULT_PARAMS_PATH = Path(__file__).with_name("twip.toml")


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
        Hex digest of the file's bytes.
    """

    values: dict[str, float]
    path: Path
    sha256: str

    def vector(self) -> list[float]:
        """Values in the order of `PARAMETER_NAMES` (the generated code's `p`)."""
        return [self.values[name] for name in PARAMETER_NAMES]

    @property
    def values_sha256(self) -> str:
        """Hex digest of the canonical values (``name = repr(float)`` in `PARAMETER_NAMES` order):
        what generated code depends on. A comment, the file's name or ``m = 2`` for ``m = 2.0``
        leave it unchanged."""
        text = "\n".join(f"{name} = {self.values[name]!r}" for name in PARAMETER_NAMES)
        return hashlib.sha256(text.encode()).hexdigest()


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
            raise ParamsError(f"{path}: key '{toml_key(key)}': unknown parameter; expected only {expected}")
    values: dict[str, float] = {}
    for key in PARAMETER_NAMES:
        if key not in table:
            raise ParamsError(f"{path}: key '{key}': missing; expected a positive number")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamsError(
                f"{path}: key '{key}': expected a positive number, got {type(value).__name__} {value!r}"
            )
        try:
            number = float(value)
        except OverflowError:   # an integer beyond the float range
            number = math.inf
        if not math.isfinite(number) or number <= 0:
            raise ParamsError(f"{path}: key '{key}': expected a positive finite number, got {value!r}")
        values[key] = number
    return PhysicalParams(values=values, path=path, sha256=hashlib.sha256(raw).hexdigest())

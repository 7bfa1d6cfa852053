"""Load and validate a parameter file.

A parameter file is TOML with exactly the keys of `PARAMETER_NAMES`, each a positive finite number
within its physical range (`twip.params.ranges.PARAMETERS`: a toy to a car). Anything else is a
`ParamsError` whose one-line message names the file, the key and what was expected (the range, cut
values), so that the CLI can print it and exit with status 2 before writing anything.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from .names import PARAMETER_NAMES
from .ranges import PARAMETERS
from .settings_table import SettingsTable
from .toml_files import read_toml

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
        number, or one outside its range (`twip.params.ranges.PARAMETERS`).
    """
    path = Path(path) if path is not None else DEFAULT_PARAMS_PATH
    raw, table = read_toml(path, "parameter file")
    entries = SettingsTable(path, table).only(PARAMETER_NAMES, unknown="unknown parameter")
    values = {key: entries.within(key, PARAMETERS[key], "a positive finite number") for key in PARAMETER_NAMES}
    return PhysicalParams(values=values, path=path, sha256=hashlib.sha256(raw).hexdigest())

"""Physical parameters of the TWIP vehicle (Table 1 of the paper), read from a TOML file."""

from .physical import (
    DEFAULT_PARAMS_PATH,
    PARAMETER_NAMES,
    PhysicalParams,
    load_params,
)
from .toml_files import ParamsError

__all__ = ["DEFAULT_PARAMS_PATH", "PARAMETER_NAMES", "ParamsError", "PhysicalParams", "load_params"]

"""Names of generated files and symbols, importable without SymPy or CasADi.

One rule for the C prefix (``twip_<model>[_param][_f32]``) and the files of a group, used by the
generator, the host build, the simulator and the checks alike.
"""

from __future__ import annotations

#: Flavours of generated code: parameter values baked in as constants (the host's and the study's
#: code), the parameter vector p as a run-time input (what a simulator stepping the mass needs), and
#: the firmware's: float32 only, baked, one file per controller, each specialised to the forms a vehicle
#: runs and without diagnostics (`twip.codegen.emit_firmware`); and the interval flavour: the param
#: flavour's instruction lists in interval arithmetic with outward rounding, NumPy only
#: (`twip.codegen.emit_interval`), for enclosures over boxes.
FLAVOURS: tuple[str, ...] = ("baked", "param", "firmware", "interval")


def check_flavour(flavour: str) -> str:
    """`flavour` if it is known; ValueError listing the flavours otherwise."""
    if flavour not in FLAVOURS:
        raise ValueError(f"flavour '{flavour}': expected one of {', '.join(FLAVOURS)}")
    return flavour


def c_prefix(model: str, flavour: str, single: bool) -> str:
    """Prefix of every C symbol and the stem of the C files, e.g. ``twip_derived_param_f32``; the
    firmware's is ``twip_<model>_fw`` (float32) or ``twip_<model>_fw64`` (its double build)."""
    check_flavour(flavour)
    if flavour == "interval":
        raise ValueError("the interval flavour is NumPy only: no C prefix")
    if flavour == "firmware":
        return f"twip_{model}_fw" + ("" if single else "64")
    return f"twip_{model}" + ("_param" if flavour == "param" else "") + ("_f32" if single else "")


def parse_c_prefix(stem: str) -> tuple[str, str, bool]:
    """(model, flavour, single) of a C file stem made by `c_prefix`."""
    if not stem.startswith("twip_"):
        raise ValueError(f"'{stem}' is not the stem of a generated C file (twip_<model>[_param][_f32])")
    rest = stem.removeprefix("twip_")
    single = rest.endswith("_f32")
    rest = rest.removesuffix("_f32")
    flavour = "param" if rest.endswith("_param") else "baked"
    return rest.removesuffix("_param"), flavour, single


def python_module(model: str, flavour: str) -> str:
    """Import path of a generated NumPy module, e.g. ``twip.generated.derived.param`` (the firmware
    flavour has none)."""
    if check_flavour(flavour) == "firmware":
        raise ValueError("the firmware flavour is C only: no NumPy module")
    return f"twip.generated.{model}.{flavour}"

"""The one vocabulary of slots (twip.params.names) against the generated code that repeats it."""

import importlib
import re
import subprocess
import sys

import pytest

from tests.support import ROOT
from twip.params import names

SLOT_ENUMS = {"x": names.State, "u": names.Torque, "p": names.Parameter, "r": names.Reference,
              "c": names.ControllerState, "k": names.Gain, "diag": names.Diagnostic, "motor": names.Motor}
MODULES = [f"twip.generated.{model}.{flavour}" for model in names.MODEL_NAMES for flavour in ("baked", "param")]


def test_slots_number_from_zero_in_the_order_written():
    for enum in SLOT_ENUMS.values():
        assert [int(member) for member in enum] == list(range(len(enum)))
        assert enum.names() == tuple(member.name for member in enum)
    assert names.Gain.lambda_3 == names.GAIN_NAMES.index("lambda_3")


@pytest.mark.parametrize("module", MODULES)
def test_generated_python_index_constants_are_the_vocabulary(module):
    """``K_LAMBDA_3 = 32`` in the generated module is `Gain.lambda_3`, for every slot of every port
    the vocabulary names; and a wrong number would be caught (the comparison is exact)."""
    code = importlib.import_module(module)
    for port, enum in SLOT_ENUMS.items():
        if port == "p" and code.FLAVOUR == "baked":
            assert not hasattr(code, "NP")   # the baked flavour has no parameter input
            continue
        for member in enum:
            assert getattr(code, f"{port}_{member.name}".upper()) == int(member), (module, port, member.name)
    assert code.NX == len(names.State) and code.NU == len(names.Torque)
    assert code.STATE == names.STATE_NAMES and code.GAINS == names.GAIN_NAMES
    assert code.K_LAMBDA_3 != code.K_LAMBDA_4


@pytest.mark.parametrize("header", ["derived/twip_derived_param.h", "paper/twip_paper.h",
                                    "derived/firmware/twip_derived_fw.h"])
def test_c_header_macros_are_the_python_constants(header):
    text = (ROOT / "generated" / header).read_text()
    prefix = re.search(r"#define (\w+)_H\b", text).group(1)
    code = importlib.import_module(f"twip.generated.{header.split('/')[0]}.param")
    macros = dict(re.findall(rf"#define {prefix}_(\w+) (\d+)\n", text))
    assert len(macros) > 100
    for name, value in macros.items():
        if hasattr(code, name):
            assert int(value) == getattr(code, name), name
    assert int(macros["K_LAMBDA_3"]) == names.Gain.lambda_3


def test_the_vocabulary_imports_without_sympy_or_numpy():
    out = subprocess.run([sys.executable, "-c", "import sys, twip.params.names; "
                          "print(sorted(m for m in ('sympy', 'numpy', 'casadi') if m in sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_an_unknown_combination_names_the_known_ones():
    with pytest.raises(ValueError, match="2S-B"):
        names.controller_function("2S-X")
    assert names.controller_function("L-B") == "control_l_b"

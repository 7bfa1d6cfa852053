"""The firmware's generated laws (generated/derived/firmware/, compiled on the host) against the
host's float32 laws of the same forms, at seeded random controller inputs: the specialisation, the
sin/cos pairs, the tanh and the one-select if_else change the rounding, not the law."""

from __future__ import annotations

import ctypes
import re

import numpy as np
import pytest

from tests.support import random_controller_inputs
from twip.codegen.emit_firmware import FIRMWARE_FORMS
from twip.codegen.generate import DEFAULT_OUT_DIR
from twip.params.names import COMBINATIONS
from twip.simulation.loop.backends import generated_module
from twip.simulation.loop.host_build import compile_shared

pytestmark = pytest.mark.cc

FIRMWARE = DEFAULT_OUT_DIR / "derived" / "firmware"
SEEDS = range(40)
#: Two float32 evaluations of one law in another operation order (and sinf/cosf/tanhf of ~1 ulp
#: against libm's): a few ulps of each term, through divisions by g_1 and psi (~1e2) and sqrt of a
#: surface: 1e-4 relative to the output's size (plus 1e-5 absolute for outputs near 0).
RTOL, ATOL = 1e-4, 1e-5


def _law(library, symbol, outputs):
    function = getattr(library, symbol)
    pointer = ctypes.POINTER(ctypes.c_float)

    def step(*inputs):
        args = [np.ascontiguousarray(a, np.float32) for a in inputs]
        outs = [np.zeros(n, np.float32) for n in outputs]
        function(*(a.ctypes.data_as(pointer) for a in (*args, *outs)))
        return outs

    return step


@pytest.fixture(scope="module")
def libraries(host_build):
    host = ctypes.CDLL(str(compile_shared(DEFAULT_OUT_DIR / "derived" / "twip_derived_f32.c", host_build, True)))
    firmware = {}
    for name in COMBINATIONS:
        source = FIRMWARE / f"twip_derived_fw_control_{name}.c"
        firmware[name] = ctypes.CDLL(str(compile_shared(source, host_build, True, include_dirs=(FIRMWARE,),
                                                         depends=(FIRMWARE / "twip_derived_fw.h",))))
    return host, firmware


def _inputs(code, seed, forms=FIRMWARE_FORMS):
    r, c, k = random_controller_inputs(seed)
    for name, value in forms.items():
        k[code.GAINS.index(name)] = value
    x = np.random.default_rng(seed).uniform(-1, 1, len(code.STATE)) * [3, 3, np.pi, 2, 3, 1.5, 0.5, 2]
    return x, r, c, k


@pytest.mark.parametrize("name", list(COMBINATIONS))
def test_firmware_law_is_the_host_law_of_its_forms(libraries, name):
    host, firmware = libraries
    code = generated_module("derived")
    sizes = (len(code.INPUTS), len(code.CONTROLLER_STATE))
    reference = _law(host, f"twip_derived_f32_control_{name}", (*sizes, len(code.DIAGNOSTICS)))
    law = _law(firmware[name], f"twip_derived_fw_control_{name}", sizes)
    for seed in SEEDS:
        inputs = _inputs(code, seed)
        expected, got = reference(*inputs)[:2], law(*inputs)
        for e, g in zip(expected, got):
            np.testing.assert_allclose(g, e, rtol=RTOL, atol=ATOL * max(1.0, float(np.abs(e).max())),
                                       err_msg=f"{name}, seed {seed}")


def test_another_form_is_not_the_firmware_law(libraries):
    """The wrong input: the host's law with the printed 2-RASMC differs from the firmware's (which is
    model-based whatever k says), so the comparison can fail."""
    host, firmware = libraries
    code = generated_module("derived")
    sizes = (len(code.INPUTS), len(code.CONTROLLER_STATE))
    reference = _law(host, "twip_derived_f32_control_2s_b", (*sizes, len(code.DIAGNOSTICS)))
    law = _law(firmware["2s_b"], "twip_derived_fw_control_2s_b", sizes)
    printed = FIRMWARE_FORMS | {"rasmc_model_based": 0.0}
    differs = 0
    for seed in SEEDS:
        inputs = _inputs(code, seed, printed)
        differs += not np.allclose(law(*inputs)[0], reference(*inputs)[0], rtol=RTOL, atol=ATOL)
    assert differs > len(SEEDS) // 2


@pytest.mark.parametrize("name", list(COMBINATIONS))
def test_the_law_in_two_parts_is_the_whole_law(libraries, name):
    """<law>_gains (k -> g, at init) then <law>_step ((x, r, c, g) -> (u, c_next)) is the whole law,
    bit for bit: the same operations on the same values, only evaluated at another time. The gains
    part is evaluated once per gain vector, then the step at many states."""
    _, firmware = libraries
    code = generated_module("derived")
    sizes = (len(code.INPUTS), len(code.CONTROLLER_STATE))
    library = firmware[name]
    whole = _law(library, f"twip_derived_fw_control_{name}", sizes)
    header = (FIRMWARE / "twip_derived_fw.h").read_text()
    n_g = int(re.search(rf"TWIP_DERIVED_FW_CONTROL_{name.upper()}_G_LEN (\d+)", header).group(1))
    gains = _law(library, f"twip_derived_fw_control_{name}_gains", (n_g,))
    step = _law(library, f"twip_derived_fw_control_{name}_step", sizes)
    for seed in SEEDS[:10]:
        x, r, c, k = _inputs(code, seed)
        (g,) = gains(k)
        for state_seed in range(4):
            x = np.random.default_rng(100 * seed + state_seed).uniform(-1, 1, len(x)) * [3, 3, np.pi, 2, 3, 1.5, 0.5, 2]
            for expected, got in zip(whole(x, r, c, k), step(x, r, c, g)):
                np.testing.assert_array_equal(got, expected, err_msg=f"{name}, seed {seed}")

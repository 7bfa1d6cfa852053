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


@pytest.mark.parametrize("name", list(COMBINATIONS))
def test_the_step_in_place_is_the_step(libraries, name):
    """twip_ctrl_step passes its state as both c and c_next: the step then gives the same torques and
    next state, bit for bit, as into another array (it reads every slot before writing it, and the
    slots of other laws' states, which it writes only into another array, keep their values)."""
    _, firmware = libraries
    code = generated_module("derived")
    sizes = (len(code.INPUTS), len(code.CONTROLLER_STATE))
    library = firmware[name]
    header = (FIRMWARE / "twip_derived_fw.h").read_text()
    n_g = int(re.search(rf"TWIP_DERIVED_FW_CONTROL_{name.upper()}_G_LEN (\d+)", header).group(1))
    gains = _law(library, f"twip_derived_fw_control_{name}_gains", (n_g,))
    step = _law(library, f"twip_derived_fw_control_{name}_step", sizes)
    function = getattr(library, f"twip_derived_fw_control_{name}_step")
    pointer = ctypes.POINTER(ctypes.c_float)
    for seed in SEEDS[:10]:
        x, r, c, k = _inputs(code, seed)
        (g,) = gains(k)
        u_apart, c_apart = step(x, r, c, g)
        args = [np.ascontiguousarray(a, np.float32) for a in (x, r, c, g)]
        u = np.zeros(sizes[0], np.float32)
        function(*(a.ctypes.data_as(pointer) for a in (*args, u, args[2])))
        np.testing.assert_array_equal(u, u_apart, err_msg=f"{name}, seed {seed}")
        np.testing.assert_array_equal(args[2], c_apart, err_msg=f"{name}, seed {seed}")


@pytest.mark.slow   # generates the firmware's laws in CasADi's order (several seconds) and compiles one
def test_the_depth_first_order_changes_no_bit(libraries, tmp_path, host_build):
    """The firmware's statements in depth-first order (twip.codegen.schedule) against CasADi's order, both
    compiled on the host without FMA contraction: the same operations on the same operands give the
    same bits (on the target, -ffp-contract=fast fuses other products: float32 rounding, which the PIL
    tolerance covers)."""
    from twip.codegen.emit_firmware import firmware_sources
    from twip.codegen.languages import C_FLOAT32_FIRMWARE
    from twip.params import load_params
    sources = firmware_sources("derived", load_params(), C_FLOAT32_FIRMWARE, "/* CasADi's order, for a test */",
                               depth_first=False)
    for file_name, text in sources.items():
        (tmp_path / file_name).write_text(text)
    name = "2s_b"
    assert (tmp_path / f"twip_derived_fw_control_{name}.c").read_text() != (
        FIRMWARE / f"twip_derived_fw_control_{name}.c").read_text().split("*/", 1)[1]   # another order
    casadi = ctypes.CDLL(str(compile_shared(tmp_path / f"twip_derived_fw_control_{name}.c", host_build, True,
                                            include_dirs=(tmp_path,), depends=(tmp_path / "twip_derived_fw.h",))))
    code = generated_module("derived")
    sizes = (len(code.INPUTS), len(code.CONTROLLER_STATE))
    for symbol in (f"twip_derived_fw_control_{name}",):
        ours, theirs = _law(libraries[1][name], symbol, sizes), _law(casadi, symbol, sizes)
        for seed in SEEDS:
            inputs = _inputs(code, seed)
            for a, b in zip(ours(*inputs), theirs(*inputs)):
                np.testing.assert_array_equal(a, b, err_msg=f"{name}, seed {seed}")

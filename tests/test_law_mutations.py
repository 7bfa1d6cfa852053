"""Mutation test of the pins of tests/law_reference.py: each mutation below breaks one law of
derivation/control_laws.py the way a slip in typing an equation would, and some pin must reject it;
the same pins must accept the laws unmutated, built the same way (so the test fails both ways).

A mutation replaces a piece of the module's source that occurs exactly once, runs the result as a
fresh module (no file is touched) and builds the law of one combination from a model's f and g
(`load_dynamics`, cached on disk), converted to CasADi as the code generator does. The first three
are the mutations that the closed-loop acceptance check of issue 7 let through; they run on both
models, the others on the derived model.
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import pytest

from tests.law_reference import PINS, Law
from twip.codegen.sympy_to_casadi import SympyToCasadi
from twip.derivation import control_laws, load_dynamics
from twip.derivation.control_symbols import (
    CONTROLLER_STATE,
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    GAIN_NAMES,
    GAINS,
    REFERENCE,
    REFERENCE_NAMES,
)
from twip.derivation.symbols import PARAMETERS, STATE
from twip.params.names import PARAMETER_NAMES, STATE_NAMES

SOURCE = Path(control_laws.__file__)
_NAMES = {"x": STATE_NAMES, "r": REFERENCE_NAMES, "c": CONTROLLER_STATE_NAMES, "k": GAIN_NAMES,
          "p": PARAMETER_NAMES, "diag": DIAGNOSTIC_NAMES}
_INPUTS = (STATE, REFERENCE, CONTROLLER_STATE, GAINS, PARAMETERS)


@dataclass(frozen=True)
class Mutation:
    """Replace `old` (which must occur once in control_laws.py) by `new`; the law of `combination`
    must then fail at least one of `pins`."""

    name: str
    old: str
    new: str
    combination: str
    pins: tuple[str, ...]
    models: tuple[str, ...] = ("derived",)


BOTH = ("derived", "paper")
RASMC = ("rasmc model_based (18)-(31)", "rasmc printed (18)-(31)", "rasmc printed_signed (18)-(31)")

MUTATIONS = (
    # --- the three of issue 7, section 8
    Mutation("alpha removed from v_d_dot in S_dot (16)",
             'k["alpha_s"] * f_2 + f_3 - k["alpha_s"] * v_d_dot)', 'k["alpha_s"] * f_2 + f_3 - v_d_dot)',
             "stw_direct", ("phi_2, psi (16)",), BOTH),
    Mutation("c_3 theta_dot removed from phi_2 (16)",
             'phi_2 = (k["alpha_s"] * k["c_2"] * e_v + k["c_3"] * theta_dot', 'phi_2 = (k["alpha_s"] * k["c_2"] * e_v',
             "stw_direct", ("phi_2, psi (16)",), BOTH),
    Mutation("sign of the omega_dot term of v_d (37) flipped",
             "- l1 * (1 - t**2) * omega_dot * y_e)", "+ l1 * (1 - t**2) * omega_dot * y_e)",
             "s_b", ("backstepping (37)",), BOTH),
    # --- outer loop
    Mutation("(33): sign of y_e's x term", "-s * (x_r - x) + c * (y_r - y)", "s * (x_r - x) + c * (y_r - y)",
             "s_d", ("tracking errors (33)",)),
    Mutation("(33): delta_e not wrapped", "heading = wrap_angle(delta_r - delta)",
             "heading = delta_r - delta", "s_d", ("tracking errors (33)",)),
    Mutation("(33): delta_e = delta - delta_r, the text's other sign", "heading = wrap_angle(delta_r - delta)",
             "heading = wrap_angle(delta - delta_r)", "s_b", ("tracking errors (33)",)),
    Mutation("dmlf: sin(delta_e / 2) for sin(delta_e)", 'k["k_delta"] * sp.sin(delta_e))',
             'k["k_delta"] * sp.sin(delta_e / 2))', "s_d", ("dmlf [16]",)),
    Mutation("(37): factor 2 of omega_d's lambda_3 term dropped", '2 * k["lambda_3"] * v_r * y_e',
             'k["lambda_3"] * v_r * y_e', "s_b", ("backstepping (37)",)),
    Mutation("(37): tanh of omega_r for the measured omega", "t = sp.tanh(omega)", "t = sp.tanh(omega_r)",
             "s_b", ("backstepping (37)",)),
    Mutation("direct: v_d = v_r cos(delta_e)", "v_d, omega_d = v_r, omega_r",
             "v_d, omega_d = v_r * sp.cos(delta_e), omega_r", "stw_direct", ("direct (4.1.4)",)),
    # --- reference rates
    Mutation("chain rule: y_dot = v cos(delta)", "y: v * sp.sin(delta)", "y: v * sp.cos(delta)",
             "s_d", ("analytic rates (chain rule)",)),
    Mutation("chain rule: omega's rate in v_d (37) left out",
             "v_d_rate = time_derivative(v_d, omega_dot=held, held=(held,))",
             "v_d_rate = time_derivative(v_d, held=(held,))", "s_b", ("analytic rates (chain rule)",)),
    Mutation("chain rule: direct omega_d_dot = 0", "omega_d_rate = omega_r_dot", "omega_d_rate = sp.S.Zero",
             "stw_direct", ("analytic rates (chain rule)",)),
    Mutation("difference: v_d_dot from omega_d_prev", '(1 - analytic) * rate(v_d, c["v_d_prev"])',
             '(1 - analytic) * rate(v_d, c["omega_d_prev"])', "s_d", ("difference rates",)),
    # --- surfaces and phi, psi
    Mutation("(10): e_delta = delta_d - delta (the text's sign)", 'e_delta, e_omega = started * c["e_delta"],',
             'e_delta, e_omega = -started * c["e_delta"],', "stw_direct", ("surfaces (10) (13) (15)",)),
    # --- the error integrals and the integrators' bounds
    Mutation("e_delta integrates omega, not e_omega", "e_delta + dt * e_omega", "e_delta + dt * omega",
             "stw_direct", ("surfaces (10) (13) (15)",)),
    Mutation("e_xv integrates v_d, not e_v (x_vd's update)", "e_xv + dt * e_v", "e_xv + dt * v_d",
             "s_b", ("surfaces (10) (13) (15)",)),
    Mutation("e_xv not bounded", 'saturate(e_xv + dt * e_v, INTEGRATOR_LIMITS["e_xv"])', "e_xv + dt * e_v",
             "s_b", ("integrator bounds",)),
    Mutation("the laws' integrators not bounded",
             "saturate(value + running * increment, INTEGRATOR_LIMITS[name])", "value + running * increment",
             "rasmc_direct", ("integrator bounds",)),
    Mutation("r_hat bounded at 1000, not the stated 100", '"r_hat1": sp.Integer(100)', '"r_hat1": sp.Integer(1000)',
             "rasmc_direct", ("integrator bounds",)),
    Mutation("e_delta bounded at 2 pi, not pi", '"e_delta": sp.pi,', '"e_delta": 2 * sp.pi,',
             "stw_direct", ("integrator bounds",)),
    Mutation("(15): S = s_2 + alpha s_3", 'S = k["alpha_s"] * s_2 + s_3', 'S = s_2 + k["alpha_s"] * s_3',
             "stw_direct", ("surfaces (10) (13) (15)",)),
    Mutation("(11): phi_1 with c_1 e_delta", 'phi_1 = k["c_1"] * e_omega + f_1', 'phi_1 = k["c_1"] * e_delta + f_1',
             "stw_direct", ("phi_1, g_1 (11)",)),
    Mutation("(16): psi = g_2 + alpha g_3", 'psi = k["alpha_s"] * g_2 + g_3', 'psi = g_2 + k["alpha_s"] * g_3',
             "stw_direct", ("phi_2, psi (16)",)),
    # --- inner laws
    Mutation("smc: eta_1 e_omega for eta_1 s_1", '- k["eta_1"] * s_1) / g_1', '- k["eta_1"] * e_omega) / g_1',
             "s_d", ("smc",)),
    Mutation("stw (12): sign of v_1", '+ c["v_1"]) / g_1', '- c["v_1"]) / g_1', "stw_direct", ("stw (12) (17)",)),
    Mutation("stw (17): v_2 integrates sign(s_2)", '-dt * k["k_4"] * sp.sign(S))', '-dt * k["k_4"] * sp.sign(s_2))',
             "stw_direct", ("stw (12) (17)",)),
    Mutation("rasmc model-based: sign of tau_com", "(equivalent + tau_nom + tau_com) / nominal",
             "(equivalent + tau_nom - tau_com) / nominal", "rasmc_direct", (RASMC[0],)),
    Mutation("rasmc printed (21): sign of tau_com", "printed = (tau_nom + tau_com) *",
             "printed = (tau_nom - tau_com) *", "rasmc_direct", (RASMC[1],)),
    Mutation("rasmc printed_signed: sign of g_1 in both loops", "sp.sign(nominal)", "sp.sign(g_1)",
             "rasmc_direct", (RASMC[2],)),
    Mutation("rasmc (24): z_aux_dot = -tau_com as printed", "z_aux: (aux, -dt * tau_nom)",
             "z_aux: (aux, -dt * tau_com)", "rasmc_direct", RASMC),
    Mutation("rasmc (27): r_hat_dot = gamma |sigma|", "(excess + sp.Abs(excess)) / (2 * gamma)",
             "(excess + sp.Abs(excess)) * gamma / 2", "rasmc_direct", RASMC),
    Mutation("rasmc (27): dead zone added to |sigma|", 'sp.Abs(sigma) - k["r_hat_dead_zone"]',
             'sp.Abs(sigma) + k["r_hat_dead_zone"]', "rasmc_direct", RASMC),
    Mutation("rasmc (27): leakage of the wrong sign", '- k["r_hat_leakage"] * r_hat', '+ k["r_hat_leakage"] * r_hat',
             "rasmc_direct", RASMC),
    Mutation("rasmc: sigma(0) = 2 z(0)", "aux = since_start(c[z_aux], -surface)",
             "aux = since_start(c[z_aux], surface)", "rasmc_direct", ("first step",)),
    Mutation("pid error difference: e_v - v_prev", 'rate(e_v, c["e_v_prev"])', 'rate(e_v, c["v_prev"])',
             "p_d", ("pid error_difference (Table 6)",)),
    Mutation("pid on measurement: v - v_d_prev", 'rate(v, c["v_prev"])', 'rate(v, c["v_d_prev"])',
             "p_d", ("pid on_measurement (Table 6)",)),
    Mutation("pid filtered: 1 - N dt for 1 + N dt", '/ (1 + k["n_filter"] * dt)', '/ (1 - k["n_filter"] * dt)',
             "p_d", ("pid filtered (Table 6)",)),
    Mutation("pid implicit: sign of the kd_v g_2 loop", '/ (1 - k["kd_v"] * g_2))', '/ (1 + k["kd_v"] * g_2))',
             "p_d", ("pid implicit (Table 6)",)),
    Mutation("pid: theta's integral integrates theta_dot", '"i_theta": (c["i_theta"], dt * theta)',
             '"i_theta": (c["i_theta"], dt * theta_dot)', "p_d", ("pid error_difference (Table 6)",)),
    # --- torques, saturation, anti-windup
    Mutation("wheels swapped", "demand = [(tau_v - tau_omega) / 2, (tau_v + tau_omega) / 2]",
             "demand = [(tau_v + tau_omega) / 2, (tau_v - tau_omega) / 2]", "s_d", ("torque mapping",)),
    Mutation("saturated flag of the right wheel only", "limited = 1 - (1 - limited) * (1 - wheel_limited)",
             "limited = wheel_limited", "stw_direct", ("saturation and anti-windup",)),
    Mutation("motor line: back-EMF of the wrong sign", "free = -damping * speed", "free = damping * speed",
             "stw_direct", ("motor line and anti-windup",)),
    Mutation("motor line unseen by the anti-windup",
             "return torque, 1 - (1 - saturated(tau - free, stall)) * (1 - saturated(on_line, limit))",
             "return torque, saturated(on_line, limit)", "rasmc_direct", ("motor line and anti-windup",)),
    Mutation("v_d_dot not zeroed while v_d is held", "v_d_dot = (1 - v_d_limited) * (",
             "v_d_dot = (1 + 0 * v_d_limited) * (", "s_b", ("v_d limit",)),
    Mutation("v_d limit not applied", 'v_d = saturate(v_d, k["v_d_limit"])', "v_d = v_d", "2s_d", ("v_d limit",)),
    Mutation("anti-windup regardless of its setting", 'running = 1 - k["anti_windup"] * limited',
             "running = 1 - limited", "rasmc_direct", ("saturation and anti-windup",)),
)


def law_module(mutation: Mutation | None = None) -> types.ModuleType:
    """control_laws.py run as a fresh module, with `mutation` applied."""
    source = SOURCE.read_text()
    if mutation is not None:
        count = source.count(mutation.old)
        if count != 1:
            raise ValueError(f"mutation {mutation.name!r}: {mutation.old!r} occurs {count} times in {SOURCE}, "
                             "expected once; update the mutation to the law's current text")
        source = source.replace(mutation.old, mutation.new)
    module = types.ModuleType("twip.derivation.mutated_control_laws")
    module.__package__ = "twip.derivation"   # its relative imports are of the real modules
    exec(compile(source, f"<{SOURCE.name}, mutated>", "exec"), module.__dict__)
    return module


def build_law(module, model: str, combination: str) -> Law:
    """The law of `combination` built by `module` from the model's f and g, as a CasADi Function
    (the codegen's conversion: much faster than lambdify on these expressions)."""
    dynamics = load_dynamics(model).expressions
    law = module.control_law(dynamics["f"], dynamics["g"], *module.COMBINATIONS[combination])
    inputs = [ca.SX.sym(part, len(symbols)) for part, symbols in zip("xrckp", _INPUTS)]
    convert = SympyToCasadi({s: inputs[i][j] for i, symbols in enumerate(_INPUTS) for j, s in enumerate(symbols)})
    outputs = [convert.matrix(law[part], f"{combination}:{part}") for part in ("u", "c_next", "log")]
    return Law(ca.Function(f"mutated_{combination}", inputs, outputs), _NAMES)


#: The combinations the mutations are built on, per model: the unmutated laws of these pass every pin.
_BUILT = {model: sorted({m.combination for m in MUTATIONS if model in m.models}) for model in BOTH}


@pytest.fixture(scope="module")
def unmutated():
    module = law_module()
    return {model: {name: build_law(module, model, name) for name in names} for model, names in _BUILT.items()}


@pytest.mark.parametrize("model", BOTH)
def test_unmutated_laws_pass_every_pin(unmutated, model):
    laws = unmutated[model]
    failures = [f for pin in PINS.values() if set(pin.combinations) & set(laws) for f in pin.run(laws, model)]
    assert not failures, "\n".join(failures[:10])


@pytest.mark.parametrize("model, mutation", [(model, m) for m in MUTATIONS for model in m.models],
                         ids=lambda value: value.name if isinstance(value, Mutation) else value)
def test_a_pin_rejects_the_mutation(model, mutation):
    law = build_law(law_module(mutation), model, mutation.combination)
    failures = {name: PINS[name].run({mutation.combination: law}, model) for name in mutation.pins}
    assert any(failures.values()), f"{mutation.name}: passed {', '.join(mutation.pins)}"


def test_the_mutations_cover_every_pin():
    """Every pin rejects some mutation (a pin no mutation reaches could be checking nothing)."""
    reached = {name for m in MUTATIONS for name in m.pins}
    assert set(PINS) - reached == set(), sorted(set(PINS) - reached)


def test_every_mutation_changes_the_law():
    """Each replacement matches once and changes the text (a no-op mutation would prove nothing)."""
    for mutation in MUTATIONS:
        assert mutation.old != mutation.new, mutation.name
        law_module(mutation)   # raises unless `old` occurs exactly once

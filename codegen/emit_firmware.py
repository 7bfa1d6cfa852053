"""The firmware's controllers: each control law specialised to the forms a vehicle runs; and the estimators.

The host's generated code computes every form a gain can select (the printed 2-RASMC beside the
model-based one, backward-difference rates beside the chain rule, four PID derivatives) and sixteen
diagnostics, so that the study can compare them at run time. An MCU runs one form and logs nothing:
the firmware's functions take the same inputs (x, r, c, k) but have the form slots of `FIRMWARE_FORMS`
substituted as constants before CasADi eliminates the common subexpressions, and return only the
torques and the next controller state. The selected forms are the shipped defaults of
``params/control.toml`` (model-based 2-RASMC, analytic reference rates, filtered PID); their slots in
``k`` are ignored by the firmware's laws, and the runtime's init refuses gains that select another
form (the header lists slot and value of each). The anti-windup is one of those forms: a vehicle never
runs without it (with it off, a stuck measurement wound r_hat up to 1.3e11 in 2,000 s and held the torque
at its limit afterwards), so init refuses anti_windup = 0. The torque limit and the r_hat remedies stay
run-time gains: they cost a few instructions. The C is written in the firmware's language
(`twip.codegen.emit_c`: sin and cos of one value in one call, the header's tanhf, CasADi's if_else as
one select), from Functions with a register per value so that those rewrites see whole values.
"""

from __future__ import annotations

import casadi as ca

from ..derivation import load_model
from ..derivation.control_laws import INTEGRATOR_LIMITS
from ..derivation.estimators import ESTIMATORS
from ..params import PhysicalParams
from ..params.names import CONTROLLER_STATE_NAMES, GAIN_NAMES
from .emit_c import emit_firmware
from .flavours import c_prefix
from .languages import Language
from .registry import BuiltFunction, FunctionSpec, build_functions

#: The forms the firmware computes: gain slot -> its value.
FIRMWARE_FORMS = {
    "rasmc_model_based": 1.0, "rasmc_signed": 0.0,                         # model-based 2-RASMC
    "rates_analytic": 1.0,                                                 # chain-rule v_d_dot, omega_d_dot
    "pid_on_measurement": 0.0, "pid_filtered": 1.0, "pid_implicit": 0.0,   # filtered PID derivative
    "anti_windup": 1.0,                                                    # integrators frozen at a limit
}
#: Outputs of a firmware law (no diagnostics).
FIRMWARE_OUTPUTS = ("u", "c_next")


def form_slots() -> tuple[tuple[int, float], ...]:
    """(index in the gain vector, value) of every slot `FIRMWARE_FORMS` fixes."""
    return tuple((GAIN_NAMES.index(name), value) for name, value in FIRMWARE_FORMS.items())


def state_limits() -> tuple[float, ...]:
    """The bound of each controller-state slot, in slot order (inf where the laws set none)."""
    return tuple(float(INTEGRATOR_LIMITS.get(name, float("inf"))) for name in CONTROLLER_STATE_NAMES)


def firmware_function(built: BuiltFunction) -> BuiltFunction:
    """`built` (a ``control_*`` function of the baked flavour) with the form slots of `k` fixed and
    only the outputs of `FIRMWARE_OUTPUTS`."""
    function = built.function
    names = function.name_in()
    if not built.spec.name.startswith("control_") or names[3] != "k" or len(names) != 4:
        raise ValueError(f"'{built.spec.name}': the firmware takes the baked control laws (x, r, c, k) only")
    inputs = [ca.SX.sym(name, function.size1_in(i)) for i, name in enumerate(names)]
    k = ca.vertsplit(inputs[3])
    for index, value in form_slots():
        k[index] = ca.SX(value)
    outputs = dict(zip(function.name_out(), function(*inputs[:3], ca.vertcat(*k))))
    ports = tuple((port, key) for port, key in built.spec.outputs if port.name in FIRMWARE_OUTPUTS)
    spec = FunctionSpec(built.spec.name, built.spec.summary.replace(", diagnostics", "")
                        + " Firmware: the forms of twip.codegen.emit_firmware.FIRMWARE_FORMS, no diagnostics.",
                        built.spec.inputs, ports)
    specialised = ca.Function(built.spec.name, inputs, [outputs[port.name] for port, _ in ports], names,
                              [port.name for port, _ in ports], {"cse": True, "live_variables": False})
    return BuiltFunction(spec, built.inputs, specialised)


def firmware_estimator(built: BuiltFunction) -> BuiltFunction:
    """An estimator step as it is, but with a register for every value (as `firmware_function`)."""
    function = built.function
    inputs = function.sx_in()
    return BuiltFunction(built.spec, built.inputs, ca.Function(
        function.name(), inputs, function.call(inputs), function.name_in(), function.name_out(),
        {"cse": True, "live_variables": False}))


def firmware_functions(functions: list[BuiltFunction]) -> list[BuiltFunction]:
    """The firmware law of every control function of `functions`, then every estimator step, in their
    order."""
    return ([firmware_function(built) for built in functions if built.spec.name.startswith("control_")]
            + [firmware_estimator(built) for built in functions if built.spec.name in ESTIMATORS])


def firmware_sources(model: str, params: PhysicalParams, language: Language, banner: str,
                     functions: list[BuiltFunction] | None = None, depth_first: bool = True) -> dict[str, str]:
    """File name -> text of the firmware's header and per-controller sources for `model` with the
    values of `params` baked in, in `language` (the firmware's float32; C double for a soft-double
    build of the same laws, which then call libm's double sin, cos and tanh). `functions` are the
    baked flavour's built functions when the caller has them already; `depth_first` False keeps CasADi's
    order of the statements (`twip.codegen.emit_c.emit_firmware`)."""
    if functions is None:
        functions = build_functions(load_model(model), "baked", params.vector())
    return emit_firmware(c_prefix(model, "firmware", language.single), firmware_functions(functions), language,
                         banner, form_slots(), state_limits(), depth_first)

"""The functions generated for every model, registered before anything is emitted.

A `FunctionSpec` names a function, its inputs (with what each array slot holds) and its outputs as
SymPy matrices of a `Model`; `build_functions` turns all of them into CasADi Functions of one
flavour in one pass.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca

from ..derivation import Model
from ..derivation.control_symbols import CONTROLLER_STATE, GAINS, REFERENCE
from ..derivation.dc_motor import MOTOR
from ..derivation.estimators import ESTIMATORS, Estimator
from ..derivation.symbols import PARAMETERS, STATE, TORQUES
from ..params.names import (
    COMBINATIONS,
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    GAIN_NAMES,
    MOTOR_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
    TORQUE_NAMES,
)
from .flavours import check_flavour
from .instructions import Instruction, instructions
from .sympy_to_casadi import SympyToCasadi


@dataclass(frozen=True)
class Port:
    """An array argument: its C/Python name, the meaning of each slot, and a short description;
    for an input, the SymPy symbols its slots hold."""

    name: str
    slots: tuple[str, ...]
    description: str
    symbols: tuple = ()

    @property
    def size(self) -> int:
        return len(self.slots)


def _matrix_slots(name: str, rows: int, cols: int) -> tuple[str, ...]:
    return tuple(f"{name}[{i}][{j}]" for i in range(rows) for j in range(cols))


STATE_PORT = Port("x", STATE_NAMES, "state", STATE)
INPUT_PORT = Port("u", TORQUE_NAMES, "wheel motor torques [N m]", TORQUES)
PARAMETER_PORT = Port("p", tuple(str(s) for s in PARAMETERS), "physical parameters (Table 1), SI units",
                      PARAMETERS)
REFERENCE_PORT = Port("r", REFERENCE_NAMES, "reference pose and velocities", REFERENCE)
CONTROLLER_STATE_PORT = Port("c", CONTROLLER_STATE_NAMES, "controller state (zeros before the first step)",
                             CONTROLLER_STATE)
GAIN_PORT = Port("k", GAIN_NAMES, "gains and control period (params/control.toml)", GAINS)
MOTOR_PORT = Port("motor", MOTOR_NAMES, "DC gearmotor datasheet values: stall torque [N m], no-load speed [rad/s]",
                  MOTOR)


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function.

    Attributes
    ----------
    name : str
        Suffix of the generated symbol (``twip_<model>_<name>``).
    summary : str
        One line for the doc comment, with the equation numbers it implements.
    inputs : tuple of Port
        Array inputs, without the parameter vector (the ``param`` flavour appends it).
    outputs : tuple of (Port, str)
        Each output port and the key of the model expression it evaluates; the key ``"jacobian:
        xdot/x"`` means the Jacobian of that expression with respect to that input.
    """

    name: str
    summary: str
    inputs: tuple[Port, ...]
    outputs: tuple[tuple[Port, str], ...]


SPECS: tuple[FunctionSpec, ...] = (
    FunctionSpec(
        "xdot", "Plant right-hand side xdot = F(x, u): kinematics (32) and dynamics (4)-(6).",
        (STATE_PORT, INPUT_PORT),
        ((Port("xdot", tuple(f"d({s})/dt" for s in STATE_NAMES), "state derivative"), "xdot"),),
    ),
    FunctionSpec(
        "fg", "Drift f and input gains g of omega_dot = f1 + g1 tau_omega, v_dot = f2 + g2 tau_v, "
        "theta_ddot = f3 + g3 tau_v (4)-(6).",
        (STATE_PORT,),
        ((Port("f", ("f1", "f2", "f3"), "drift terms"), "f"),
         (Port("g", ("g1", "g2", "g3"), "input gains"), "g")),
    ),
    FunctionSpec(
        "mass_matrix", "Mass matrix M_bar(z) of eq. (3) in z = [omega, v, theta_dot], row-major.",
        (STATE_PORT,),
        ((Port("M_bar", _matrix_slots("M_bar", 3, 3), "mass matrix, row-major 3x3"), "M_bar"),),
    ),
    FunctionSpec(
        "linearization", "Jacobians A = dF/dx and B = dF/du of the plant right-hand side, row-major.",
        (STATE_PORT, INPUT_PORT),
        ((Port("A", _matrix_slots("A", 8, 8), "dF/dx, row-major 8x8"), "jacobian:xdot/x"),
         (Port("B", _matrix_slots("B", 8, 2), "dF/du, row-major 8x2"), "jacobian:xdot/u")),
    ),
    FunctionSpec(
        "dc_motor", "Torques of voltage-limited DC gearmotors for commanded torques u (twip.derivation.dc_motor).",
        (STATE_PORT, INPUT_PORT, MOTOR_PORT),
        ((Port("u_motor", TORQUE_NAMES, "wheel torques the motors give [N m]"), "dc_motor:u"),
         (Port("duty", ("duty_l", "duty_r"), "V / V_s of each motor, in [-1, 1]"), "dc_motor:duty")),
    ),
) + tuple(
    FunctionSpec(
        f"control_{name}", f"Controller step, inner loop {inner}, outer loop {outer} (7)-(37): "
        "torques, next controller state, diagnostics.",
        (STATE_PORT, REFERENCE_PORT, CONTROLLER_STATE_PORT, GAIN_PORT),
        ((Port("u", TORQUE_NAMES, "wheel motor torques [N m]"), f"control_{name}:u"),
         (Port("c_next", CONTROLLER_STATE_NAMES, "controller state after this step"), f"control_{name}:c_next"),
         (Port("diag", DIAGNOSTIC_NAMES, "diagnostics of this step"), f"control_{name}:log")),
    )
    for name, (inner, outer) in COMBINATIONS.items()
)




def estimator_spec(estimator: Estimator) -> FunctionSpec:
    """The `FunctionSpec` of an estimator step of twip.derivation.estimators. Its ports are named
    ``<estimator>_<port>`` (their sizes differ from the controllers' ports of the same short name);
    its parameters are inputs of their own, so the step is the same in every flavour."""
    inputs = tuple(Port(f"{estimator.name}_{port.name}", port.slots, f"{estimator.name} input {port.name}",
                        port.symbols) for port in estimator.inputs)
    outputs = tuple((Port(f"{estimator.name}_{port.name}_out" if port.name in {p.name for p in estimator.inputs}
                          else f"{estimator.name}_{port.name}", port.slots, f"{estimator.name} output {port.name}"),
                     f"estimator:{estimator.name}:{port.name}") for port in estimator.outputs)
    return FunctionSpec(estimator.name, estimator.summary.split("\n\n")[0].replace("\n", " "), inputs, outputs)


@functools.cache
def _estimator(name: str) -> Estimator:
    """The estimator `name` of twip.derivation.estimators, derived once per process (SymPy: ~2 s for all)."""
    return ESTIMATORS[name]()


@functools.cache
def estimator_specs() -> tuple[FunctionSpec, ...]:
    """Every estimator's `FunctionSpec`, in the order of ``ESTIMATORS``."""
    return tuple(estimator_spec(_estimator(name)) for name in ESTIMATORS)


@functools.cache
def _build_estimator(spec: FunctionSpec) -> ca.Function:
    """The CasADi Function of an estimator spec: inputs mapped, each step defined in turn, outputs
    (the same in every flavour and model: built once per process)."""
    estimator = _estimator(spec.name)
    symbols = [ca.SX.sym(port.name, port.size) for port in spec.inputs]
    mapping = {}
    for port, sx in zip(spec.inputs, symbols):
        mapping.update(zip(port.symbols, ca.vertsplit(sx)))
    converter = SympyToCasadi(mapping)
    context = f"estimator '{spec.name}'"
    for symbol, expr in estimator.steps:
        converter.define(symbol, expr, context)
    outputs = {port.name: port.expr for port in estimator.outputs}
    values = [converter.matrix(outputs[key.rsplit(":", 1)[1]], f"{context}, output '{port.name}'")
              for port, key in spec.outputs]
    return ca.Function(spec.name, symbols, values, [p.name for p in spec.inputs], [p.name for p, _ in spec.outputs],
                       {"cse": True})


def port_constants(port: Port) -> list[tuple[str, int]]:
    """The index constants of a port, as the C header's macros and the generated Python's names spell
    them (without the file's prefix): its size (``NX``, ``NU``, ``NP`` for x, u, p, else
    ``<PORT>_LEN``), then one ``<PORT>_<SLOT>`` per slot whose name is an identifier
    (``K_LAMBDA_3 = 32``)."""
    size = {"x": "NX", "u": "NU", "p": "NP"}.get(port.name, f"{port.name.upper()}_LEN")
    constants = [(size, port.size)]
    if all(slot.isidentifier() for slot in port.slots):
        constants += [(f"{port.name}_{slot}".upper(), index) for index, slot in enumerate(port.slots)]
    return constants


def ports_of(functions: list[BuiltFunction]) -> list[Port]:
    """Every port of `functions`, inputs and outputs, each name once, in order of first use."""
    seen: dict[str, Port] = {}
    for built in functions:
        for port in built.inputs + tuple(p for p, _ in built.spec.outputs):
            seen.setdefault(port.name, port)
    return list(seen.values())


#: Each model's SymPy -> SX conversion, shared by its flavours (model object id -> (model, result)).
_CONVERTED: dict[int, tuple] = {}


def _converted(model: Model) -> tuple[dict, list[list]]:
    """The input symbols and, per spec of `SPECS`, its outputs converted to SX with the parameters as
    the symbol ``p`` (the ``param`` flavour's; the baked one substitutes values into them): one
    conversion per model and process, whatever the flavours built from it."""
    if id(model) in _CONVERTED and _CONVERTED[id(model)][0] is model:
        return _CONVERTED[id(model)][1]
    ports = {port.name: port for spec in SPECS for port in spec.inputs} | {"p": PARAMETER_PORT}
    symbols = {name: ca.SX.sym(name, port.size) for name, port in ports.items()}
    mapping = {}
    for name, port in ports.items():
        mapping.update(zip(port.symbols, ca.vertsplit(symbols[name])))
    converter = SympyToCasadi(mapping)
    converted = []
    for spec in SPECS:
        values = []
        for port, key in spec.outputs:
            context = f"model '{model.name}', function '{spec.name}', output '{port.name}'"
            if key.startswith("jacobian:"):
                of, wrt = key.removeprefix("jacobian:").split("/")
                of_sx = converter.matrix(model[of], context)
                jac = ca.jacobian(of_sx, symbols[wrt])
                value = ca.densify(ca.reshape(jac.T, -1, 1))  # row-major
            else:
                value = converter.matrix(model[key], context)
            if value.numel() != port.size:
                raise ValueError(f"{context}: {value.numel()} entries, port declares {port.size}")
            values.append(value)
        converted.append(values)
    _CONVERTED[id(model)] = (model, (symbols, converted))
    return symbols, converted


@dataclass(frozen=True)
class BuiltFunction:
    spec: FunctionSpec
    inputs: tuple[Port, ...]  # including p for the param flavour
    function: ca.Function

    @functools.cached_property
    def program(self) -> list[Instruction]:
        """The decoded instruction list, shared by every language's emitter (decoded once)."""
        return instructions(self.function)


def build_functions(model: Model, flavour: str, parameter_values: list[float] | None) -> list[BuiltFunction]:
    """CasADi Functions for every spec, sharing one SymPy -> SX conversion.

    Parameters
    ----------
    model : Model
    flavour : {"baked", "param"}
        ``baked`` substitutes `parameter_values` as constants (folded by CasADi); ``param`` takes
        the parameter vector as a last run-time input.
    parameter_values : list of float or None
        Required for ``baked``, in the order of `PARAMETERS`.
    """
    check_flavour(flavour)
    if (flavour == "baked") != (parameter_values is not None):
        raise ValueError("parameter values are required for the baked flavour and only for it")
    symbols, converted = _converted(model)
    p = symbols["p"]
    built = []
    for spec, values in zip(SPECS, converted):
        outputs = [ca.substitute(value, p, ca.DM(parameter_values)) if flavour == "baked" else value
                   for value in values]
        inputs = spec.inputs + ((PARAMETER_PORT,) if flavour == "param" else ())
        function = ca.Function(
            spec.name, [symbols[port.name] for port in inputs], outputs,
            [port.name for port in inputs], [port.name for port, _ in spec.outputs], {"cse": True},
        )
        built.append(BuiltFunction(spec, inputs, function))
    built += [BuiltFunction(spec, spec.inputs, _build_estimator(spec)) for spec in estimator_specs()]
    return built

"""The forward subsystem of the TWIP at rest, exactly, from twip's symbolic model and settings files.

At rest in yaw (delta = omega = 0, equal wheel torques) the yaw plane is invariant (`forward_model`
checks f1 = 0 at omega = 0 exactly) and the forward states z = (e_xv, v, theta, theta_dot) obey

    e_xv' = v,  v' = a_v(theta, theta_dot, u),  theta' = theta_dot,  theta_dot' = a_th(theta, theta_dot, u)

with u = tau_v = tau_l + tau_r. From twip's f and g (`twip.derivation.load_dynamics`), with the
parameters as exact rationals,

    a_v = N_v(s, c, w, u) / den(s),   a_th = N_th(s, c, w, u) / den(s),

s = sin theta, c = cos theta, w = theta_dot, N_v, N_th polynomials and den(s) > 0 the determinant of
the mass matrix (up to a constant factor): the module checks that this is the form SymPy gives.
The polynomials live in the ring Q[s, c, q, w, u] with q = 1/den (`RING`).

The actuator (`twip.derivation.control_laws.motor_limited`, per wheel, both wheels alike at rest):
the demand sigma / 2 (sigma = -K z) is clipped to the motor's line at the shaft speed
nu = v / r - theta_dot, -b nu +- T_s (b = T_s / no_load_speed), then to +-L. Where the two ranges
meet, |b nu| <= T_s + L (checked on the certified set), the two clips are one,

    u = clip(sigma, lo(nu), hi(nu)),  hi(nu) = min(2 L, 2 T_s - 2 b nu),  lo(nu) = -hi(-nu),

and the command lies on the motor's line, so the plant's DC motor (duty clipped to [-1, 1], with the
same T_s and no-load speed) gives exactly the commanded torque: its duty (tau + b nu) / T_s is within
[-1, 1]. So the plant's motor needs no pieces of its own (`actuator_lemma`).

The inputs of a certificate (`Inputs`) are the parameter, gain and limit values as exact rationals of
their shortest decimal representation, i.e. the numbers written in the settings files.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from fractions import Fraction

import flint

#: Variables of the model ring: sin theta, cos theta, 1/den, theta_dot, the held torque tau_v.
RING_VARS = ("s", "c", "q", "w", "u")
RING = flint.fmpq_mpoly_ctx.get(RING_VARS, "lex")

LQR_KEYS = ("k_e_xv", "k_e_v", "k_theta", "k_theta_dot")
WEIGHT_KEYS = ("q_e_xv", "q_e_v", "q_theta", "q_theta_dot", "r_v")


def exact(value: float) -> Fraction:
    """The rational of the shortest decimal that round-trips to `value` (what a settings file says)."""
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {value!r}")
    return Fraction(repr(float(value)))


def fq(x) -> flint.fmpq:
    """`x` as a python-flint rational."""
    x = Fraction(x)
    return flint.fmpq(x.numerator, x.denominator)


@dataclass(frozen=True)
class Inputs:
    """What a certificate is made for, all exact rationals (keys as in the settings files).

    Attributes
    ----------
    params : dict
        Physical parameters (``params/twip.toml``).
    gains, weights : dict
        The ``[lqr]`` gains and weights.
    torque_limit, stall_torque, no_load_speed : Fraction
        The laws' actuator (``[actuator]``): the drive's limit L, the motor line's T_s and no-load speed.
    dt : Fraction
        The control period.
    plant_motor : dict
        The plant's motor (``[plant]`` of the scenarios): ``{"kind": "dc", "stall_torque", "no_load_speed"}``
        or ``{"kind": "torque"}``.
    failure : dict
        ``fall_angle`` (an upper decimal of the computed angle) and ``speed_limit``.
    code : dict
        sha256 of the derivation's dynamics and laws stages (`twip.derivation.dynamics_hash`).
    """

    params: dict
    gains: dict
    weights: dict
    torque_limit: Fraction
    stall_torque: Fraction
    no_load_speed: Fraction
    dt: Fraction
    plant_motor: dict = field(default_factory=dict)
    failure: dict = field(default_factory=dict)
    code: dict = field(default_factory=dict)

    @property
    def u0(self) -> Fraction:
        """Bound of |tau_v| = |tau_l + tau_r| with tau_omega = 0: twice the drive's limit."""
        return 2 * self.torque_limit

    @property
    def damping(self) -> Fraction:
        """b = T_s / no-load speed [N m s/rad]."""
        return self.stall_torque / self.no_load_speed

    @property
    def K(self) -> list[Fraction]:
        """The LQR gains (k_e_xv, k_e_v, k_theta, k_theta_dot)."""
        return [self.gains[k] for k in LQR_KEYS]

    def to_json(self) -> dict:
        """This object as JSON-able data (exact values as strings)."""
        def text(d):
            """Text."""
            return {k: (str(v) if isinstance(v, Fraction) else v) for k, v in d.items()}
        return {"params": text(self.params), "gains": text(self.gains), "weights": text(self.weights),
                "torque_limit": str(self.torque_limit), "stall_torque": str(self.stall_torque),
                "no_load_speed": str(self.no_load_speed), "dt": str(self.dt),
                "plant_motor": text(self.plant_motor), "failure": text(self.failure), "code": dict(self.code)}

    @classmethod
    def from_json(cls, data: dict) -> Inputs:
        """The object of `to_json`'s data."""
        def frac(d):
            """Frac."""
            return {k: (v if k == "kind" else Fraction(v)) for k, v in d.items()}
        return cls(frac(data["params"]), frac(data["gains"]), frac(data["weights"]),
                   Fraction(data["torque_limit"]), Fraction(data["stall_torque"]), Fraction(data["no_load_speed"]),
                   Fraction(data["dt"]), frac(data.get("plant_motor", {})), frac(data.get("failure", {})),
                   dict(data.get("code", {})))

    def sha256(self) -> str:
        """One digest over every input (the certificate's banner records it)."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()

    def differences(self, other: Inputs) -> list[str]:
        """Human-readable differences against `other` (empty when equal)."""
        mine, theirs = self.to_json(), other.to_json()
        out = []
        for group in mine:
            a, b = mine[group], theirs.get(group)
            if isinstance(a, dict):
                b = b or {}
                for key in sorted(set(a) | set(b)):
                    if a.get(key) != b.get(key):
                        out.append(f"{group}.{key}: certificate {a.get(key)} != current {b.get(key)}")
            elif a != b:
                out.append(f"{group}: certificate {a} != current {b}")
        return out


def current_inputs(params=None, control=None, scenarios=None) -> Inputs:
    """The `Inputs` of twip's settings files (or of the given `PhysicalParams`, `ControlSettings`,
    `Scenarios`).

    Raises
    ------
    ValueError
        When the laws have no torque limit or no motor line (the certificate's pieces need both).
    """
    from ...derivation import dynamics_hash, laws_hash
    from ...params import load_params
    from ...params.control import load_control
    from ...params.scenarios import load_scenarios
    from ...simulation.scenarios.scenario_runs import simulation_settings
    params = load_params() if params is None else params
    control = load_control() if control is None else control
    scenarios = load_scenarios() if scenarios is None else scenarios
    lqr = control.gains["lqr"]
    if not (control.torque_limit > 0 and control.stall_torque > 0 and control.no_load_speed > 0):
        raise ValueError("the saturated certificate needs [actuator] torque_limit, stall_torque and no_load_speed > 0")
    if scenarios.motor == "dc":
        dc = scenarios.dc_motor
        plant = {"kind": "dc", "stall_torque": exact(dc.stall_torque), "no_load_speed": exact(dc.no_load_speed)}
    else:
        plant = {"kind": str(scenarios.motor)}
    failure = simulation_settings(scenarios, params)["failure"]
    fall = Fraction(f"{failure.fall_angle:.12g}") + Fraction(1, 10**12)   # a decimal above the computed angle
    return Inputs({k: exact(v) for k, v in params.values.items()},
                  {k: exact(lqr[k]) for k in LQR_KEYS},
                  {k: exact(lqr[k]) for k in WEIGHT_KEYS},
                  exact(control.torque_limit), exact(control.stall_torque), exact(control.no_load_speed),
                  Fraction(1) / exact(control.rate_hz), plant,
                  {"fall_angle": fall, "speed_limit": exact(failure.speed_limit)},
                  {"dynamics_sha256": dynamics_hash("derived"), "laws_sha256": laws_hash("derived")})


def actuator_lemma(inputs: Inputs, nu_max_sq: Fraction) -> list[str]:
    """Problems with the actuator's pieces on a set where |shaft speed|^2 <= nu_max_sq (empty: none).

    With |b nu| <= T_s + L the motor line's torque range [-b nu - T_s, -b nu + T_s] meets [-L, L], so
    clip(clip(x, line), [-L, L]) = clip(x, line n [-L, L]) (the two clips are one), and every command
    is on the motor's line; a plant motor with the same T_s and no-load speed then gives exactly the
    command (its duty (tau + b nu) / T_s is within [-1, 1]); an ideal torque plant too.
    """
    out = []
    b, T_s, L = inputs.damping, inputs.stall_torque, inputs.torque_limit
    if not (b * b * nu_max_sq <= (T_s + L) ** 2):
        out.append(f"the shaft speed reaches {math.sqrt(nu_max_sq):.4g} rad/s on the set, beyond (T_s + L) / b = "
                   f"{float((T_s + L) / b):.4g}: the motor's line and the drive's limit may not meet")
    plant = inputs.plant_motor
    if plant.get("kind") == "dc":
        if plant.get("stall_torque") != T_s or plant.get("no_load_speed") != inputs.no_load_speed:
            out.append(f"the plant's DC motor ({plant.get('stall_torque')} N m, {plant.get('no_load_speed')} rad/s) "
                       f"differs from the laws' motor line ({T_s} N m, {inputs.no_load_speed} rad/s): the command "
                       "need not be what the plant's motor gives")
    elif plant.get("kind") != "torque":
        out.append(f"unknown plant motor {plant!r}")
    return out


@dataclass(frozen=True)
class ForwardModel:
    """The forward subsystem's polynomials in `RING`.

    Attributes
    ----------
    den : fmpq_mpoly
        den(s) > 0 (a polynomial in s alone, even).
    N_th, N_v : fmpq_mpoly
        Numerators of theta_ddot and v_dot (in s, c, w, u).
    """

    inputs: Inputs
    den: flint.fmpq_mpoly
    N_th: flint.fmpq_mpoly
    N_v: flint.fmpq_mpoly

    @property
    def a_th(self):
        """theta_ddot = q N_th."""
        return RING.gens()[2] * self.N_th

    @property
    def a_v(self):
        """v_dot = q N_v."""
        return RING.gens()[2] * self.N_v

    def den_coeffs(self) -> list[Fraction]:
        """den(s) = sum_k coeffs[k] s^k."""
        d = self.den.to_dict()
        top = max(m[0] for m in d)
        return [Fraction(str(d.get((k, 0, 0, 0, 0), 0))) for k in range(int(top) + 1)]

    def rhs_float(self):
        """(theta, w, u) -> (a_v, a_th) as NumPy functions (float64), for exploration and falsification."""
        import numpy as np
        nth, nv = _to_float_terms(self.N_th), _to_float_terms(self.N_v)
        dd = [float(x) for x in self.den_coeffs()]

        def ev(terms, s, c, w, u):
            """Ev."""
            out = 0.0
            for (i, j, _k, a, b), coef in terms:
                out = out + coef * s**i * c**j * w**a * u**b
            return out

        def f(theta, w, u):
            """F."""
            s, c = np.sin(theta), np.cos(theta)
            den = sum(d * s**k for k, d in enumerate(dd))
            return ev(nv, s, c, w, u) / den, ev(nth, s, c, w, u) / den
        return f


def _to_float_terms(p):
    return [(tuple(int(e) for e in m), float(Fraction(str(cf)))) for m, cf in p.to_dict().items()]


def sympy_to_ring(expr, s, c, w, u):
    """A SymPy polynomial in s, c, w, u with rational coefficients -> `RING` element."""
    import sympy as sp
    poly = sp.Poly(sp.expand(expr), s, c, w, u)
    if not poly.domain.is_QQ and not poly.domain.is_ZZ:
        raise ValueError(f"coefficients not rational: {poly.domain}")
    return RING.from_dict({(i, j, 0, a, b): fq(Fraction(int(cf.p), int(cf.q)))
                           for (i, j, a, b), cf in poly.terms()}) if poly.terms() else RING.from_dict({})


_MODELS: dict = {}


def forward_model(inputs: Inputs, model: str = "derived") -> ForwardModel:
    """The forward subsystem of twip's symbolic model `model` with the parameters of `inputs` (kept
    per parameter values for the process).

    Raises
    ------
    ArithmeticError
        When f + g u at rest is not of the form N(sin, cos, theta_dot, u) / den(sin) with one den, or
        when the yaw plane is not invariant (f1 != 0 at omega = 0).
    """
    key = (model, json.dumps(inputs.to_json()["params"], sort_keys=True))
    if key in _MODELS:
        return ForwardModel(inputs, *_MODELS[key])
    import sympy as sp

    from ...derivation import load_dynamics
    from ...derivation.symbols import PARAMETERS, omega, theta, theta_dot

    dyn = load_dynamics(model)
    f, g = dyn["f"], dyn["g"]
    u = sp.Symbol("u", real=True)
    S, C, W = sp.symbols("S C W", real=True)
    values = {p: sp.Rational(inputs.params[p.name].numerator, inputs.params[p.name].denominator)
              for p in PARAMETERS}
    if sp.simplify(f[0].subs(omega, 0)) != 0:
        raise ArithmeticError("f1 is not 0 at omega = 0: the yaw plane is not invariant")
    parts = []
    for row in (1, 2):   # v_dot = f2 + g2 tau_v, theta_ddot = f3 + g3 tau_v
        expr = sp.together((f[row] + g[row] * u).subs(omega, 0).subs(values))
        num, den = sp.fraction(expr)
        num = sp.expand(num).subs({sp.sin(theta): S, sp.cos(theta): C, theta_dot: W})
        den = sp.expand(den).subs({sp.sin(theta): S, sp.cos(theta): C})
        if theta in (num.free_symbols | den.free_symbols):
            raise ArithmeticError(f"row {row}: theta outside sin/cos")
        den = sp.expand(sp.Poly(den, C).as_expr().subs(C**2, 1 - S**2))   # c^2 -> 1 - s^2
        if C in den.free_symbols or den.free_symbols - {S}:
            raise ArithmeticError(f"row {row}: den is not a polynomial in sin theta: {den}")
        parts.append((num, den))
    (num_v, den_v), (num_th, den_th) = parts
    ratio = sp.simplify(den_v / den_th)
    if not ratio.is_Rational:
        raise ArithmeticError("v and theta rows have different denominators")
    num_v = num_v / ratio
    if not sp.Poly(den_th, S).eval(0) > 0:
        num_th, den_th, num_v = -num_th, -den_th, -num_v
    polys = (sympy_to_ring(den_th, S, C, W, u), sympy_to_ring(num_th, S, C, W, u), sympy_to_ring(num_v, S, C, W, u))
    _MODELS[key] = polys
    return ForwardModel(inputs, *polys)

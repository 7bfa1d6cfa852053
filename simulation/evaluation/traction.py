"""The floor's contact forces on each wheel that a run demands, and the friction coefficient they need.

The plant assumes rolling without slip or skid; these are the forces that assumption needs. They
follow by Newton-Euler from a run's logged state, torques and state derivatives, for the vehicle of
``derivation/twip_mechanics.py``: axle centre P at height r moving at v along the heading e_1
(e_2 to the left, e_3 up), heading rate omega, tilt theta positive with the centre of mass ahead
(G = P + l sin(theta) e_1 + l cos(theta) e_3), left wheel at +D/2 e_2, each motor torque tau_i acting
between the body and its wheel about the axle. On each wheel the floor pushes with F_i along e_1
(forward), S_i along e_2 (to the left) and N_i along e_3 (up), at the contact point r below its centre.

Accelerations (e_1, e_2 turn with the heading: de_1/dt = omega e_2, de_2/dt = -omega e_1):

    a_G = (v_dot + l cos(theta) theta_ddot - l sin(theta) (theta_dot^2 + omega^2)) e_1
          + (v omega + 2 l cos(theta) theta_dot omega + l sin(theta) omega_dot) e_2
          + z_c'' e_3,
    z_c = r + l cos(theta),  z_c'' = -l (sin(theta) theta_ddot + cos(theta) theta_dot^2),
    a_i = (v_dot -+ omega_dot D / 2) e_1 + (v -+ omega D / 2) omega e_2      (wheel centres; left -, right +)

- Normal forces. Vertically, N_l + N_r = (m + 2 M_W) g + m z_c''. About the roll axis e_1 through the
  midpoint of the contact line, the floor's moment (D / 2) (N_l - N_r) (no other external force has a
  moment about it) equals the rate of the system's angular momentum there:

      (D / 2) (N_l - N_r) = -m z_c a_G2 - 2 M_W r v omega - (J_theta theta_dot + 2 J_W v / r) omega,

  the lateral accelerations of the body and the wheels at their heights, and the gyroscopic moments of
  the body's pitch rate and the wheels' spin turned at omega. Exact within the model's inertias
  (no products of inertia, roll inertia equal to J_delta, no wheel inertia about a diameter); nothing
  else is neglected.
- Longitudinal friction, from each wheel's spin about its axle (the body's reaction -tau_i acts on the
  body, not in this equation): J_W phi_i'' = tau_i - r F_i, with phi_i'' = (v_dot -+ omega_dot D / 2) / r
  by the rolling constraint, so F_i = (tau_i - J_W phi_i'') / r.
- Lateral friction: S_l + S_r = m a_G2 + 2 M_W v omega (the turn's centripetal force). How the two
  wheels share it is not fixed by the rigid model (both lie on one axle); it is shared in proportion to
  the normal forces, so that both wheels need the same lateral friction coefficient (a wheel off the
  floor carries none).

The required friction coefficient of a wheel is hypot(F_i, S_i) / N_i, infinite where N_i <= 0 (the
wheel lifts off).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...params.names import PARAMETER_NAMES, STATE_NAMES

#: Wheel order of every (n, 2) array here, as the torques (tau_l, tau_r).
WHEELS = ("left", "right")

_X = {name: STATE_NAMES.index(name) for name in STATE_NAMES}


@dataclass(frozen=True)
class ContactForces:
    """The floor's forces on the wheels, one row per sample, columns (left, right) [N].

    Attributes
    ----------
    normal : ndarray (n, 2)
        N_l, N_r, up.
    longitudinal : ndarray (n, 2)
        F_l, F_r, forward along the heading.
    lateral : ndarray (n, 2)
        S_l, S_r, to the left.
    """

    normal: np.ndarray
    longitudinal: np.ndarray
    lateral: np.ndarray


@dataclass(frozen=True)
class TractionSummary:
    """The traction a run demands, over all samples and both wheels.

    Attributes
    ----------
    peak_friction : float
        Largest required friction coefficient (inf when a wheel lifts off; NaN when every sample is NaN).
    peak_time : float
        Its time [s].
    peak_wheel : str
        Its wheel, ``"left"`` or ``"right"``.
    min_normal : float
        Smallest normal force [N] (<= 0: lift-off).
    min_normal_time : float
        Its time [s].
    """

    peak_friction: float
    peak_time: float
    peak_wheel: str
    min_normal: float
    min_normal_time: float

    @property
    def lift_off(self) -> bool:
        """Whether a wheel's normal force reached 0 or below."""
        return bool(self.min_normal <= 0)


def _parameter_values(params) -> dict[str, float]:
    """name -> value of a `PhysicalParams`, a mapping by name, or a vector in `PARAMETER_NAMES` order."""
    values = params if isinstance(params, Mapping) else getattr(params, "values", params)   # PhysicalParams.values
    if isinstance(values, Mapping):
        missing = [name for name in PARAMETER_NAMES if name not in values]
        if missing:
            raise ValueError(f"params: missing {', '.join(missing)}; expected {', '.join(PARAMETER_NAMES)}")
        return {name: float(values[name]) for name in PARAMETER_NAMES}
    if isinstance(values, (Sequence, np.ndarray)) and len(values) == len(PARAMETER_NAMES):
        return dict(zip(PARAMETER_NAMES, (float(value) for value in values)))
    raise ValueError(f"params: expected PhysicalParams, a mapping or {len(PARAMETER_NAMES)} values in the order "
                     f"{', '.join(PARAMETER_NAMES)}, got {type(params).__name__}")


def _rows(name: str, array, columns: int, rows: int | None = None) -> np.ndarray:
    """`array` as float (n, columns); ValueError naming it otherwise. A single sample may be 1-D."""
    value = np.asarray(array, dtype=float)
    value = value[np.newaxis] if value.ndim == 1 else value
    if value.ndim != 2 or value.shape[1] != columns or (rows is not None and value.shape[0] != rows):
        expected = f"({'n' if rows is None else rows}, {columns})"
        raise ValueError(f"{name}: expected shape {expected}, got {np.shape(array)}")
    return value


def contact_forces(state, torques, state_rates, params) -> ContactForces:
    """The floor's forces on each wheel for the logged motion (module docstring).

    Parameters
    ----------
    state : array_like (n, 8)
        x, y, delta, omega, x_v, v, theta, theta_dot (``STATE_NAMES``).
    torques : array_like (n, 2)
        tau_l, tau_r [N m], as applied to the plant.
    state_rates : array_like (n, 8)
        The plant's xdot at the same samples (omega_dot, v_dot and theta_ddot are used).
    params : PhysicalParams, mapping or sequence
        The plant's g, M_W, m, r, l, J_W, J_theta, J_delta, D (a vector in `PARAMETER_NAMES` order).

    Returns
    -------
    ContactForces

    Raises
    ------
    ValueError
        For arrays of other shapes, or parameters that are not the nine of `PARAMETER_NAMES`.
    """
    state = _rows("state", state, len(STATE_NAMES))
    n = state.shape[0]
    torques = _rows("torques", torques, 2, n)
    rates = _rows("state_rates", state_rates, len(STATE_NAMES), n)
    p = _parameter_values(params)
    g, M_W, m, r, l, J_W, J_theta, D = (p[name] for name in ("g", "M_W", "m", "r", "l", "J_W", "J_theta", "D"))

    omega, v, theta, theta_dot = (state[:, _X[name]] for name in ("omega", "v", "theta", "theta_dot"))
    omega_dot, v_dot, theta_ddot = rates[:, _X["omega"]], rates[:, _X["v"]], rates[:, _X["theta_dot"]]
    sin, cos = np.sin(theta), np.cos(theta)

    a_G2 = v * omega + 2 * l * cos * theta_dot * omega + l * sin * omega_dot   # body CoM, to the left
    z_ddot = -l * (sin * theta_ddot + cos * theta_dot**2)                       # body CoM, up
    z_c = r + l * cos

    total = (m + 2 * M_W) * g + m * z_ddot
    roll = m * z_c * a_G2 + 2 * M_W * r * v * omega + (J_theta * theta_dot + 2 * J_W * v / r) * omega
    difference = -2.0 * roll / D                                                # N_l - N_r
    normal = np.column_stack([(total + difference) / 2, (total - difference) / 2])

    half_turn = omega_dot * D / 2
    wheel_acceleration = np.column_stack([(v_dot - half_turn) / r, (v_dot + half_turn) / r])   # phi_l'', phi_r''
    longitudinal = (torques - J_W * wheel_acceleration) / r

    lateral_total = m * a_G2 + 2 * M_W * v * omega
    on_floor = np.maximum(normal, 0.0)
    carried = on_floor.sum(axis=1)
    share = np.divide(on_floor, carried[:, np.newaxis], out=np.full_like(on_floor, 0.5),
                      where=carried[:, np.newaxis] > 0)
    lateral = lateral_total[:, np.newaxis] * share
    return ContactForces(normal=normal, longitudinal=longitudinal, lateral=lateral)


def required_friction(forces: ContactForces) -> np.ndarray:
    """The friction coefficient each wheel needs, hypot(F_i, S_i) / N_i; inf where N_i <= 0.

    Parameters
    ----------
    forces : ContactForces

    Returns
    -------
    ndarray (n, 2)
        (left, right); NaN where a force is NaN.
    """
    friction = np.hypot(forces.longitudinal, forces.lateral)
    normal = forces.normal
    mu = np.divide(friction, normal, out=np.full_like(friction, np.inf), where=normal > 0)
    return np.where(np.isnan(friction) | np.isnan(normal), np.nan, mu)


def traction_summary(time, forces: ContactForces) -> TractionSummary:
    """Peak required friction and smallest normal force of a run, with their times.

    Parameters
    ----------
    time : array_like (n,)
        Sample times [s].
    forces : ContactForces
        Of the same n samples.

    Returns
    -------
    TractionSummary

    Raises
    ------
    ValueError
        When there are no samples or `time` does not match the forces.
    """
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size == 0 or forces.normal.shape != (time.size, 2):
        raise ValueError(f"time: expected n > 0 sample times for forces of shape (n, 2), got time of shape "
                         f"{time.shape} and forces of shape {forces.normal.shape}")
    mu = required_friction(forces)
    if np.all(np.isnan(mu)):
        peak, peak_time, wheel = float("nan"), float("nan"), WHEELS[0]
    else:
        row, column = np.unravel_index(np.argmax(np.where(np.isnan(mu), -np.inf, mu)), mu.shape)
        peak, peak_time, wheel = float(mu[row, column]), float(time[row]), WHEELS[column]
    normal = np.where(np.isnan(forces.normal), np.inf, forces.normal)
    row = np.unravel_index(np.argmin(normal), normal.shape)[0]
    return TractionSummary(peak_friction=peak, peak_time=peak_time, peak_wheel=wheel,
                           min_normal=float(normal.min()), min_normal_time=float(time[row]))


def wheel_speeds(state, params) -> np.ndarray:
    """Each wheel's speed relative to the body, the motor shaft's [rad/s]: (v -+ omega D / 2) / r - theta_dot.

    Parameters
    ----------
    state : array_like (n, 8)
        As `contact_forces`.
    params : PhysicalParams, mapping or sequence
        As `contact_forces` (r and D are used).

    Returns
    -------
    ndarray (n, 2)
        (left, right).
    """
    state = _rows("state", state, len(STATE_NAMES))
    p = _parameter_values(params)
    omega, v, theta_dot = (state[:, _X[name]] for name in ("omega", "v", "theta_dot"))
    half_turn = omega * p["D"] / 2
    return np.column_stack([(v - half_turn) / p["r"] - theta_dot, (v + half_turn) / p["r"] - theta_dot])

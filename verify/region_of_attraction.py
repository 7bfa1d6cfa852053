"""Region of attraction (beyond the paper): the initial tilts and tilt rates each controller
recovers from with the actuator limits on, sampled; and a sampled Lyapunov estimate for the LQR
inner loop from its linearization (a level set in which no counterexample was found by a random and a
local search: evidence, not a proof, until a proof lands).

**Sampled.** Seeded uniform samples of the initial state (`Box`), each simulated with the
settings of the scenario file (torque limit and anti-windup of the gains, failure criteria,
motors) to a fixed time. The inner loops alone at rest (v_d = omega_d = 0: ``control_rasmc_direct``,
``control_lqr_direct``) get theta(0) and theta_dot(0); the full loops (``control_2s_b``,
``control_l_b``) on the circle also get x, y and heading offsets from its start pose. A sample
*converges* when its run has not failed and at its end |theta|, |theta_dot| and |v - v_d| (inner
loop) or the position error (full loop) are within `TOLERANCES`. The estimate of a family of
samples is the largest |theta(0)| such that every sample with smaller |theta(0)| converged, with
the bracket up to the smallest one that did not, and the converging fraction with its Wilson
interval, each at n = N/4, N/2 and N (the first n samples of the same seeded sequence), which
shows how the estimate's uncertainty shrinks with the count. Each sample is one call of the
whole-run backend (the loop of `twip.simulation.simulate` in C, about 5 ms per 5 s run).

**Sampled Lyapunov estimate** (the code's `certificate`; the word is kept for the proof to come).
V = z' P z on the forward subsystem z = (e_xv, v, theta, theta_dot) of the LQR
inner loop, P from the discrete Lyapunov equation J' P J - P = -(Q + K' R K) of J, the Jacobian
at upright rest of one control period of the generated controller and RK4 plant (the map the
simulation iterates; Q, R the weights of ``[lqr]``, K its gains). The level c is the largest
for which V(F(z)) < V(z) at every sampled point of {V <= c} under the nonlinear period map F,
capped so that the set lies within the fall angle and the speed limit. F is the generated law with
its torque saturation, so the set may reach beyond |tau| <= torque_limit; a bound on the periods a
run from the set can spend at the limit (V falls by a sampled least amount in each of them) keeps
it within the saturation_time, so that no failure criterion can end such a run. The points are
`CERTIFICATE_DIRECTIONS` rays uniform in the P-metric times `CERTIFICATE_RADII` radii, then
`CERTIFICATE_VALIDATION` fresh points uniform in the set's volume (the random search), then a local
search from the `LOCAL_SEARCH_POINTS` points where V fell least (relative to V), each moved
`LOCAL_SEARCH_STEPS` times to the neighbour, of `LOCAL_SEARCH_CANDIDATES` random ones in the set,
where V falls least; a point found where V does not fall lowers the level below it. This is
evidence, not a proof: a pocket of increase between samples can be missed; zero failures among the
validation points bounds its volume fraction by -ln(0.05) / n ~ 3 / n at 95 % confidence. The yaw states
are at rest (delta = omega = 0, which the dynamics keep there, checked), as in every sample. No
certificate is given for 2S-B or the 2-RASMC inner loop: sign(s) and |s|^(1/2) have no
derivative on the surface s = 0 where upright rest lies, so there is no linearization whose
quadratic V could be tested (the paper's own V of Theorems 1-5 are not quadratic, and r_hat is a
growing state); they get the sampled estimate only.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from ..figures import save, subplots
from ..params.control import LQR_GAIN_KEYS
from ..params.names import ControllerState, Diagnostic, Gain, Reference, State
from ..simulation import Run, simulate
from ..simulation.batch import cached_backend, map_tasks
from ..simulation.loop.backends import generated_module
from ..simulation.loop.closed_loop import rk4
from ..simulation.scenarios.scenario_runs import constant_reference, simulation_settings, trajectory_run
from .check import Check
from .inner_loop import JACOBIAN_STEP

INNER = ("control_rasmc_direct", "control_lqr_direct")
FULL = ("control_2s_b", "control_l_b")
CERTIFIED = "control_lqr_direct"
TRAJECTORY = "circle"
#: Samples per family and controller, and the seed, of `twip verify`: 2048 runs, 24 s of CPU in all
#: (34-47 s of wall time on the two shared cores of the reference machine; see the README).
SAMPLES = 256
SEED = 8
#: Processes of the batches (one per controller): the two cores of the reference machine.
WORKERS = 2
#: Where the whole-run backend is compiled (as `twip verify --build-dir`).
BUILD_DIR = Path("build") / "host"
#: Simulated time of each sample [s]. The slowest converging samples settle (enter and stay within
#: `TOLERANCES`) within 3 s (inner) and 4.5 s (full, from offsets); with the default samples every
#: label is the one an 8 s run gives (measured; at 3 s, 10 to 100 samples per family were still
#: "not converged").
DURATIONS = {"inner": 4.0, "full": 5.0}
#: A converged run at its end. The shipped cases are at 1e-4 of these after 1-2 s; a run still
#: recovering at the end is not counted as converged. Upright on the circle needs no tilt (the
#: steady turn at 0.5 m/s, 0.5 rad/s has theta = 0), so the full loop uses the same bounds.
TOLERANCES = {"theta": 0.01, "theta_dot": 0.05, "e_v": 0.05, "position": 0.05}   # rad, rad/s, m/s, m
#: Sampled rates: from near rest (|theta_dot(0)| <= 1 rad/s, a vehicle released by hand), and wide
#: (20 rad/s, beyond the edge of both inner loops' sets, ~8 and ~15 rad/s). Position and heading
#: offsets of the full loop: about the circle's start pose, whose own errors are 0.42 m and pi/6;
#: the full loops' converging set ends within 0.05 to 0.1 m of it (the offsets family shows where).
NEAR_REST_RATE, WIDE_RATE = 1.0, 20.0
POSITION_OFFSET, HEADING_OFFSET = 0.3, 0.5
#: Certificate sampling: rays x radii, then validation points uniform in the level set.
CERTIFICATE_DIRECTIONS, CERTIFICATE_RADII, CERTIFICATE_VALIDATION = 2000, 50, 20000
#: The local search: starting points, moves, and candidates per move (a move's step starts at a
#: tenth of the set's size in the P-metric and halves when no candidate is worse).
LOCAL_SEARCH_POINTS, LOCAL_SEARCH_STEPS, LOCAL_SEARCH_CANDIDATES = 200, 25, 8
#: Two-sided 95 % normal quantile (Wilson interval); -ln(0.05) for the zero-failure volume bound.
WILSON_Z, ZERO_FAILURE_FACTOR = 1.959963984540054, -math.log(0.05)
FORWARD_STATES = ("x_v", "v", "theta", "theta_dot")
YAW_STATES = ("delta", "omega")


@dataclass(frozen=True)
class Box:
    """Half-widths of a uniform box of initial states: |theta(0)| <= theta [rad], |theta_dot(0)| <=
    theta_dot [rad/s], x, y offsets up to `position` [m] and the heading's up to `heading` [rad]."""

    theta: float
    theta_dot: float
    position: float = 0.0
    heading: float = 0.0

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 5): theta, theta_dot, dx, dy, d_delta. The first n rows of a larger draw with the same
        generator state are these (rows are drawn in order)."""
        widths = np.array([self.theta, self.theta_dot, self.position, self.position, self.heading])
        return rng.uniform(-1.0, 1.0, size=(n, 5)) * widths


@dataclass(frozen=True)
class Family:
    """Samples of one box for the controllers of one loop ("inner" at rest or "full" on the circle)."""

    name: str
    loop: str
    box: Box
    controllers: tuple[str, ...]
    gate: bool          # the configured theta(0) must lie inside this family's estimate


def families(fall_angle: float) -> tuple[Family, ...]:
    """The families of the check, theta sampled up to the fall angle (beyond it a run has failed)."""
    return (Family("near rest", "inner", Box(fall_angle, NEAR_REST_RATE), INNER, True),
            Family("wide", "inner", Box(fall_angle, WIDE_RATE), INNER, False),
            Family("start pose", "full", Box(fall_angle, NEAR_REST_RATE), FULL, True),
            Family("offsets", "full", Box(fall_angle, NEAR_REST_RATE, POSITION_OFFSET, HEADING_OFFSET), FULL, False))


@dataclass
class SampleOutcomes:
    """The end of each run of a batch: final states (n, 8), failure time (NaN when none) and reason."""

    final_state: np.ndarray
    failed_at: np.ndarray
    failure: list
    final_reference: np.ndarray


def simulate_samples(run: Run, initial_states: np.ndarray, backend) -> SampleOutcomes:
    """Simulate `run` from each row of `initial_states` (n, 8), each in one call of the whole-run
    backend (`twip.simulation.loop.whole_run.WholeRunBackend`, about 5 ms per 5 s run); only the ends
    are kept (a one-row log)."""
    finals, failed_at, failures = [], [], []
    for state in np.asarray(initial_states, dtype=float):
        log = simulate(dataclasses.replace(run, initial_state=state, log_period=run.duration), backend)
        finals.append(log.final_state)
        failed_at.append(np.nan if log.failed_at is None else log.failed_at)
        failures.append(log.failure)
    dt = run.dt
    end = np.asarray(run.reference(int(round(run.duration / dt)) * dt), dtype=float)
    return SampleOutcomes(np.array(finals).reshape(-1, len(State)), np.array(failed_at), failures, end)


def _template(inputs, family: Family, controller: str, durations: dict) -> Run:
    scenarios, params = inputs.scenarios, inputs.params
    duration = durations[family.loop]
    if family.loop == "inner":
        return Run(controller, constant_reference(0.0, 0.0), np.zeros(len(State)),
                   duration, inputs.gains(),
                   np.array(params.vector()), **simulation_settings(scenarios, params))
    return trajectory_run(scenarios.trajectories[TRAJECTORY], controller, inputs.gains(), params, scenarios, duration)


def initial_states(run: Run, samples: np.ndarray) -> np.ndarray:
    """(n, 8): `run`'s initial pose plus the offsets of `samples` (`Box.sample`), tilt and rate
    set, every other state at rest."""
    x0 = np.tile(np.asarray(run.initial_state, dtype=float), (len(samples), 1))
    for column, slot in ((2, State.x), (3, State.y), (4, State.delta)):
        x0[:, slot] += samples[:, column]
    x0[:, State.theta], x0[:, State.theta_dot] = samples[:, 0], samples[:, 1]
    return x0


def outcomes(run: Run, batch: SampleOutcomes, loop: str) -> list[str]:
    """Per sample: "converged", the failure reason, or "not converged at T s"."""
    x, r = batch.final_state, batch.final_reference
    near = ((np.abs(x[:, State.theta]) <= TOLERANCES["theta"])
            & (np.abs(x[:, State.theta_dot]) <= TOLERANCES["theta_dot"]))
    if loop == "inner":
        near &= np.abs(x[:, State.v] - r[Reference.v_r]) <= TOLERANCES["e_v"]
    else:
        error = np.hypot(x[:, State.x] - r[Reference.x_r], x[:, State.y] - r[Reference.y_r])
        near &= error <= TOLERANCES["position"]
    return [reason if reason is not None else ("converged" if ok else f"not converged at {run.duration:g} s")
            for reason, ok in zip(batch.failure, near)]


def wilson(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval of a binomial fraction k / n."""
    if n == 0:
        return 0.0, 1.0
    p, z2 = k / n, z * z
    centre, half = (p + z2 / (2 * n)) / (1 + z2 / n), z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def bound_estimate(values: np.ndarray, converged: np.ndarray, half_width: float) -> tuple[float, float]:
    """(below, first) of one sampled coordinate (|theta(0)| or |theta_dot(0)|): every sample with a
    smaller |value| than `first` converged, `below` the largest of them (0 when none); `first` is
    the smallest |value| that did not (`half_width` if all did). The boundary the samples resolve
    lies in [below, first]."""
    size = np.abs(values)
    first = float(size[~converged].min()) if (~converged).any() else half_width
    shown = size[converged & (size < first)]
    return (float(shown.max()) if len(shown) else 0.0), first


@dataclass(frozen=True)
class Estimate:
    """The estimate of one family and controller from its first n samples.

    Attributes
    ----------
    n, converged : int
    wilson : (float, float)
        95 % Wilson interval of the converging fraction.
    tilt, tilt_bracket : float
        Every sample with |theta(0)| < tilt_bracket converged; `tilt` is the largest of them [rad].
    rate, rate_bracket : float
        The same for |theta_dot(0)| [rad/s].
    """

    n: int
    converged: int
    wilson: tuple[float, float]
    tilt: float
    tilt_bracket: float
    rate: float
    rate_bracket: float

    @property
    def fraction(self) -> float:
        return self.converged / self.n if self.n else float("nan")


def estimates(samples: np.ndarray, labels: list[str], box: Box) -> list[Estimate]:
    """At n = N/4, N/2, N (the prefixes of the seeded sequence)."""
    n_all = len(samples)
    out = []
    for n in sorted({max(1, n_all // 4), max(1, n_all // 2), n_all}):
        ok = np.array([label == "converged" for label in labels[:n]])
        tilt = bound_estimate(samples[:n, 0], ok, box.theta)
        rate = bound_estimate(samples[:n, 1], ok, box.theta_dot)
        out.append(Estimate(n, int(ok.sum()), wilson(int(ok.sum()), n), *tilt, *rate))
    return out


@dataclass
class SampledRegion:
    family: Family
    controller: str
    samples: np.ndarray
    labels: list[str]
    estimates: list[Estimate]
    seconds: float

    @property
    def final(self) -> Estimate:
        return self.estimates[-1]


def _run_controller(task: tuple) -> tuple[list[list[str]], float]:
    """One task: every family of `parts` for `controller`, `task` = (inputs, controller, parts,
    durations, build_dir); the labels per family and the seconds. (A module-level function, so that
    a worker process can run it.)"""
    inputs, controller, parts, durations, build_dir = task
    began = time.perf_counter()
    run = _template(inputs, parts[0][0], controller, durations)
    x0 = np.concatenate([initial_states(run, drawn) for _, drawn in parts])
    labels = outcomes(run, simulate_samples(run, x0, cached_backend("c", "derived", build_dir)), parts[0][0].loop)
    split = np.cumsum([len(drawn) for _, drawn in parts])[:-1]
    return [list(chunk) for chunk in np.split(np.array(labels, dtype=object), split)], time.perf_counter() - began


def sampled_regions(inputs, samples: int = SAMPLES, seed: int = SEED, say: Callable[[str], None] | None = None,
                    workers: int = WORKERS, controllers: tuple[str, ...] = INNER + FULL,
                    durations: dict | None = None, build_dir: Path = BUILD_DIR) -> dict[tuple[str, str], SampledRegion]:
    """Every family of `families` for each of its controllers in `controllers`: (family name,
    controller) -> region.

    The families' generators are children of ``SeedSequence(seed)``; the controllers of a family
    share its samples. Each controller's families run as one batch (`simulate_samples`) for
    `durations` (default `DURATIONS`), the batches on `workers` processes (1: in this one); the
    result does not depend on `workers`.
    """
    durations = DURATIONS | (durations or {})
    unknown = sorted(set(controllers) - set(INNER + FULL))
    if unknown:
        raise ValueError(f"region of attraction: unknown controllers {unknown}; expected some of {INNER + FULL}")
    if not (isinstance(samples, int) and samples >= 1):
        raise ValueError(f"region of attraction: samples must be an integer >= 1, got {samples!r}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"region of attraction: workers must be an integer >= 1, got {workers!r}")
    chosen = families(simulation_settings(inputs.scenarios, inputs.params)["failure"].fall_angle)
    children = np.random.SeedSequence(seed).spawn(len(chosen))
    drawn = {f.name: f.box.sample(np.random.default_rng(child), samples) for f, child in zip(chosen, children)}
    tasks = {controller: [(f, drawn[f.name]) for f in chosen if controller in f.controllers]
             for controller in FULL + INNER if controller in controllers}   # the longest batches first
    total = sum(samples * len(parts) for parts in tasks.values())
    start, done = time.perf_counter(), 0

    def report(controller, labels):
        nonlocal done
        done += sum(len(chunk) for chunk in labels)
        if say:
            rate = done / (time.perf_counter() - start)
            say(f"verify: region of attraction {done}/{total} samples ({controller}: "
                f"{sum(chunk.count('converged') for chunk in labels)} converged; {rate:.0f} samples/s)")

    results = map_tasks(_run_controller, {controller: (inputs, controller, parts, durations, build_dir)
                                          for controller, parts in tasks.items()},
                        workers=workers, on_done=lambda controller, task, result: report(controller, result[0]))
    out = {}
    for family in chosen:
        for controller in (c for c in family.controllers if c in tasks):
            labels, seconds = results[controller]
            chunk = labels[[f for f, _ in tasks[controller]].index(family)]
            out[(family.name, controller)] = SampledRegion(family, controller, drawn[family.name], chunk,
                                                           estimates(drawn[family.name], chunk, family.box), seconds)
    return out


@dataclass
class Certificate:
    """The sampled Lyapunov estimate {z' P z <= c} of the LQR inner loop (c = 0: none, `reason` says
    why): V fell over one period at every point of a random and a local search in it.

    Attributes
    ----------
    P : ndarray (4, 4)
        Of z = (e_xv, v, theta, theta_dot).
    c : float
    caps : dict
        The level each limit allows ("fall angle", "speed limit", "V decrease", and where they lowered
        it "fresh samples", "local search" (a counterexample's V) and "saturation held"); c is the
        smallest.
    unsaturated : float
        Below this level no wheel torque is at its limit (the linear law acts).
    saturated_periods : float
        Bound on the periods at the limit of a run from the set: (c - unsaturated) / the smallest
        decrease of V over a sampled period at the limit (V falls monotonically in the set).
    spectral_radius : float
        Of the period map's Jacobian J at rest.
    points, validation, validation_failures : int
        Sampled points (rays x radii), validation points, and those where V did not decrease.
    local_points, local_failures : int
        Points the local search evaluated, and those where V did not decrease (each lowered c).
    yaw_drift : float
        Largest |delta|, |omega| after a period from the yaw at rest (0: the plane is invariant).
    """

    P: np.ndarray
    c: float
    caps: dict
    unsaturated: float
    saturated_periods: float
    spectral_radius: float
    points: int
    validation: int
    validation_failures: int
    yaw_drift: float
    reason: str | None = None
    local_points: int = 0
    local_failures: int = 0

    def V(self, z: np.ndarray) -> np.ndarray:
        """V = z' P z of each row of `z`."""
        z = np.atleast_2d(z)
        return np.einsum("ni,ij,nj->n", z, self.P, z)

    def tilt_at_rest(self) -> float:
        """Largest theta(0) of the set with every other forward state at 0."""
        return math.sqrt(self.c / self.P[2, 2]) if self.c > 0 else 0.0

    def tilt_in_slice(self) -> float:
        """Largest |theta(0)| of the slice e_xv = v = 0 (theta_dot free): where the samples are."""
        return math.sqrt(self.c * np.linalg.inv(self.P[2:, 2:])[0, 0]) if self.c > 0 else 0.0

    def tilt_anywhere(self) -> float:
        """Largest |theta| of the whole set."""
        return math.sqrt(self.c * np.linalg.inv(self.P)[2, 2]) if self.c > 0 else 0.0

    def contains(self, theta, theta_dot) -> np.ndarray:
        """Whether (e_xv, v, theta, theta_dot) = (0, 0, theta, theta_dot) lies in the set."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        z = np.zeros((len(theta), 4))
        z[:, 2], z[:, 3] = theta, theta_dot
        return (self.V(z) <= self.c) if self.c > 0 else np.zeros(len(z), bool)


def period_map(inputs, controller: str = CERTIFIED, model: str = "derived"):
    """F: (4, m) forward states -> ((8, m) plant states one control period later, (m,) whether a
    wheel torque was at its limit): the generated controller with the reference at rest, the
    motors if configured, then the plant's RK4 substeps, as `twip.simulation.simulate` does."""
    code = generated_module(model)
    k, p = inputs.gains(model), np.array(inputs.params.vector(), dtype=float)
    settings = simulation_settings(inputs.scenarios, inputs.params)
    dt = float(k[Gain.dt])
    h, substeps = dt / settings["substeps"], settings["substeps"]
    motor = None if settings["motor"] is None else np.array(settings["motor"], dtype=float)
    forward = [State[n] for n in FORWARD_STATES]
    saturated_i = Diagnostic.saturated
    step = getattr(code, controller)

    def F(z):
        z = np.asarray(z, dtype=float)
        m = z.shape[1]
        x = np.zeros((len(State), m))
        x[forward] = z
        c = np.zeros((len(ControllerState), m))
        c[ControllerState.started] = 1.0   # x_vd = delta_d = 0: e_xv = x_v, e_delta = delta
        c[ControllerState.e_xv], c[ControllerState.e_delta] = x[State.x_v], x[State.delta]
        u, _, diag = (np.asarray(a, dtype=float) for a in step(x, np.zeros((len(Reference), m)), c, k, p))
        at_limit = diag[saturated_i] > 0.5
        if motor is not None:
            u, duty = (np.asarray(a, dtype=float) for a in code.dc_motor(x, u, motor, p))
            at_limit = at_limit | np.any(np.abs(duty) >= 1.0, axis=0)
        for _ in range(substeps):
            x = np.asarray(rk4(code.xdot, x, u, p, h), dtype=float)
        return x, at_limit
    return F


def _quadratic(P, z):
    return np.einsum("im,ij,jm->m", z, P, z)


def _saturated_periods(V, drop, at_limit, levels_sq, unsaturated):
    """Per level of `levels_sq`: a bound on the periods at the limit of a run starting below it.
    V falls monotonically in the set, by at least the band's smallest sampled drop at the limit in
    each band (level_{j-1}, level_j], and never reaches the limit below `unsaturated`; so the
    periods at the limit between two levels are at most their difference over that drop."""
    band = np.searchsorted(levels_sq, V)          # point in (levels[j-1], levels[j]] -> j
    inside = at_limit & (band < len(levels_sq))
    least = np.full(len(levels_sq), np.inf)
    np.minimum.at(least, band[inside], drop[inside])
    lower = np.maximum(np.concatenate([[0.0], levels_sq[:-1]]), unsaturated)
    width = np.maximum(levels_sq - lower, 0.0)
    per_band = np.where(np.isfinite(least), width / least, 0.0)
    return np.cumsum(per_band)


def period_jacobian(F) -> np.ndarray:
    """dF/dz (4, 4) of a `period_map` F at rest, by central differences of JACOBIAN_STEP."""
    forward = [State[n] for n in FORWARD_STATES]
    J = np.empty((4, 4))
    for j in range(4):
        e = np.zeros((4, 2))
        e[j] = JACOBIAN_STEP, -JACOBIAN_STEP
        out = F(e)[0][forward]
        J[:, j] = (out[:, 0] - out[:, 1]) / (2 * JACOBIAN_STEP)
    return J


def certificate(inputs, seed: int = SEED, directions: int = CERTIFICATE_DIRECTIONS, radii: int = CERTIFICATE_RADII,
                validation: int = CERTIFICATE_VALIDATION, model: str = "derived") -> Certificate:
    """The sampled Lyapunov estimate of the LQR inner loop (module docstring).

    The rays give the level up to which V decreases at every sampled point (the last radial level
    before one where it does not), capped by the fall angle and the speed limit. The validation
    points, uniform in that set, count where V does not decrease (c drops below them if any).
    Then c is lowered to the largest radial level from which the bound on the periods at the
    torque limit (`_saturated_periods`, over all sampled points) stays within the scenario file's
    saturation_time, so that no failure criterion can end a run from the set.
    """
    forward = [State[n] for n in FORWARD_STATES]
    yaw = [State[n] for n in YAW_STATES]
    F = period_map(inputs, CERTIFIED, model)
    J = period_jacobian(F)
    radius = float(np.abs(np.linalg.eigvals(J)).max())
    lqr = inputs.control.gains["lqr"]
    K = np.array([[lqr[key] for key in LQR_GAIN_KEYS[:4]]])
    Q = np.diag([lqr[q] for q in ("q_e_xv", "q_e_v", "q_theta", "q_theta_dot")]) + lqr["r_v"] * K.T @ K
    none = dict(c=0.0, caps={}, unsaturated=0.0, saturated_periods=0.0, spectral_radius=radius, points=0,
                validation=0, validation_failures=0, yaw_drift=0.0)
    if not radius < 1.0:
        return Certificate(np.zeros((4, 4)), **none,
                           reason=f"the linearized period map is unstable (spectral radius {radius:.4g})")
    P = solve_discrete_lyapunov(J.T, Q)
    P = (P + P.T) / 2
    if not np.linalg.eigvalsh(P).min() > 0:
        return Certificate(P, **none, reason="the Lyapunov solution P is not positive definite")
    inverse = np.linalg.inv(P)
    failure = simulation_settings(inputs.scenarios, inputs.params)["failure"]
    limit = inputs.control.torque_bound
    caps = {"fall angle": failure.fall_angle ** 2 / inverse[2, 2],
            "speed limit": failure.speed_limit ** 2 / inverse[1, 1]}
    unsaturated = (2 * limit) ** 2 / float((K @ inverse @ K.T)[0, 0]) if math.isfinite(limit) else math.inf
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(len(families(1.0)) + 1)[-1])
    L = np.linalg.cholesky(P)

    def on_shell(n):   # n points with V = 1, uniform in direction in the P-metric
        w = rng.standard_normal((n, 4))
        return np.linalg.solve(L.T, (w / np.linalg.norm(w, axis=1, keepdims=True)).T)

    def evaluate(z):   # V, its drop over a period (NaN where not finite), at the limit, yaw drift
        after, at_limit = F(z)
        v0, v1 = _quadratic(P, z), _quadratic(P, after[forward])
        return v0, np.where(np.isfinite(v1), v0 - v1, np.nan), at_limit, float(np.abs(after[yaw]).max())

    levels = math.sqrt(min(caps.values())) * np.arange(1, radii + 1) / radii
    shell = on_shell(directions)
    points = np.concatenate([shell * rho for rho in levels], axis=1)
    V, drop, at_limit, drift = evaluate(points)
    decreasing = (drop > 0).reshape(radii, directions).all(axis=1)
    first_bad = int(np.argmin(decreasing)) if not decreasing.all() else radii
    caps["V decrease"] = levels[first_bad - 1] ** 2 if 0 < first_bad < radii else (math.inf if first_bad else 0.0)
    c = float(min(caps.values()))
    failures = inside = 0
    if c > 0:
        fresh = on_shell(validation) * (math.sqrt(c) * rng.uniform(0.0, 1.0, validation) ** 0.25)
        V_fresh, drop_fresh, limit_fresh, drift_fresh = evaluate(fresh)
        drift = max(drift, drift_fresh)
        bad = ~(drop_fresh > 0)
        failures = int(bad.sum())
        if failures:
            caps["fresh samples"] = c = float(V_fresh[bad].min()) * (1 - 1e-9)
        V, drop, at_limit = (np.concatenate(pair) for pair in
                             ((V, V_fresh), (drop, drop_fresh), (at_limit, limit_fresh)))
        points = np.concatenate([points, fresh], axis=1)
    local_points = local_failures = 0
    if c > 0:
        c, local_points, local_failures = _local_search(evaluate, P, L, points, V, drop, c, rng)
        if local_failures:
            caps["local search"] = c
    sampled = (drop > 0) & (V <= c)
    if math.isfinite(limit) and (at_limit & sampled).any():
        unsaturated = min(unsaturated, float(V[at_limit & sampled].min()))
    levels_sq = np.append(levels[levels ** 2 < c] ** 2, c) if c > 0 else np.array([0.0])
    periods = _saturated_periods(V[sampled], drop[sampled], at_limit[sampled], levels_sq, unsaturated)
    within = np.flatnonzero(periods * inputs.control.dt <= failure.saturation_time)
    if len(within) < len(levels_sq):
        caps["saturation held"] = c = float(levels_sq[within[-1]]) if len(within) else 0.0
    bound = float(periods[within[-1]]) if len(within) else math.inf
    if c > 0:
        inside = int(np.sum(V_fresh <= c))
    reason = None if c > 0 else "V does not decrease at the smallest sampled level"
    return Certificate(P, c, caps, float(unsaturated), bound, radius, directions * radii, inside, failures, drift,
                       reason, local_points, local_failures)


def _local_search(evaluate, P, L, points, V, drop, c, rng):
    """(c, points evaluated, counterexamples): hill-climb the relative drop (V - V(F(z))) / V down from
    the `LOCAL_SEARCH_POINTS` sampled points of {V <= c} where it is least, keeping every candidate in
    the set; a candidate where V does not fall lowers c below its V (module docstring)."""
    inside = np.flatnonzero((V <= c) & np.isfinite(drop) & (V > 0))
    if not len(inside):
        return c, 0, 0
    rel = drop[inside] / V[inside]
    start = inside[np.argsort(rel)[:LOCAL_SEARCH_POINTS]]
    count = len(start)
    z = points[:, start]
    best = rel[np.argsort(rel)[:LOCAL_SEARCH_POINTS]]
    step = np.full(count, 0.1 * math.sqrt(c))
    evaluated, failures, worst_v = 0, 0, []
    for _ in range(LOCAL_SEARCH_STEPS):
        trial = np.repeat(z, LOCAL_SEARCH_CANDIDATES, axis=1)
        w = rng.standard_normal((count * LOCAL_SEARCH_CANDIDATES, 4))
        trial = trial + np.linalg.solve(L.T, w.T) * np.repeat(step, LOCAL_SEARCH_CANDIDATES)
        vt = _quadratic(P, trial)
        trial = np.where(vt > c, trial * np.sqrt(c / np.maximum(vt, 1e-300)), trial)   # back onto the set
        v1, d1, _, _ = evaluate(trial)
        evaluated += trial.shape[1]
        bad = ~(d1 > 0)
        if bad.any():
            failures += int(bad.sum())
            worst_v.append(float(v1[bad].min()))
        score = np.where(np.isfinite(d1), d1 / np.maximum(v1, 1e-300), -np.inf).reshape(count, -1)
        pick = np.argmin(score, axis=1)
        better = score[np.arange(count), pick] < best
        chosen = trial.reshape(4, count, -1)[:, np.arange(count), pick]
        z = np.where(better, chosen, z)
        best = np.where(better, score[np.arange(count), pick], best)
        step = np.where(better, step, step / 2)
    if worst_v:
        c = min(c, min(worst_v) * (1 - 1e-9))
    return c, evaluated, failures


_COLOURS = {"converged": "#2e7d32", "fall": "#c62828", "speed": "#ef6c00", "saturation": "#6a1b9a",
            "non-finite": "#000000", "not converged": "#9e9e9e"}


def _scatter(ax, region: SampledRegion, columns=(0, 1), size=5) -> None:
    shown = ax.get_legend_handles_labels()[1]
    for label in sorted(set(region.labels)):
        chosen = np.array([lab == label for lab in region.labels])
        colour = next((v for k, v in _COLOURS.items() if label.startswith(k)), "#1565c0")
        ax.scatter(region.samples[chosen, columns[0]], region.samples[chosen, columns[1]], s=size, color=colour,
                   label=None if label in shown else label)


def _ellipse(ax, cert: Certificate) -> None:
    angle = np.linspace(0, 2 * np.pi, 200)
    L = np.linalg.cholesky(cert.P[2:, 2:] / cert.c)
    ring = np.linalg.solve(L.T, np.vstack([np.cos(angle), np.sin(angle)]))
    ax.plot(ring[0], ring[1], color="#1565c0", linewidth=1.5, label=f"Lyapunov estimate (sampled): V <= {cert.c:.4g}")


def plot(regions: dict, cert: Certificate, theta0: float, out: Path) -> list[str]:
    """``region_of_attraction.png``: (theta(0), theta_dot(0)) of the inner loops' samples by
    outcome, the configured theta(0) starred, the near-rest estimate dashed, the sampled Lyapunov estimate's slice
    drawn (and zoomed); ``region_of_attraction_full.png``: the full loops from the start pose, and
    their position offsets. Returns the file names."""
    def finish(ax, title, xlabel="theta(0) [rad]", ylabel="theta_dot(0) [rad/s]"):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7, loc="upper right")

    def marks(ax, region):
        ax.plot(theta0, 0.0, "k*", markersize=9, label=f"configured theta(0) = {theta0:g}")
        for sign in (1, -1):
            ax.axvline(sign * region.final.tilt, color="k", linestyle="--", linewidth=0.8)

    names = []
    fig, axes = subplots(1, 3, figsize=(15, 4.8))
    for ax, controller in zip(axes, INNER):
        for family in ("wide", "near rest"):
            _scatter(ax, regions[(family, controller)])
        if controller == CERTIFIED and cert.c > 0:
            _ellipse(ax, cert)
        marks(ax, regions[("near rest", controller)])
        finish(ax, f"{controller} at rest: near rest (|theta_dot(0)| <= {NEAR_REST_RATE:g}) and wide")
    ax = axes[2]
    for family in ("wide", "near rest"):
        _scatter(ax, regions[(family, CERTIFIED)], size=9)
    if cert.c > 0:
        _ellipse(ax, cert)
        ax.set_xlim(-1.6 * cert.tilt_in_slice(), 1.6 * cert.tilt_in_slice())
        reach = math.sqrt(cert.c * np.linalg.inv(cert.P[2:, 2:])[1, 1])
        ax.set_ylim(-1.6 * reach, 1.6 * reach)
    ax.plot(theta0, 0.0, "k*", markersize=11, label=f"configured theta(0) = {theta0:g}")
    finish(ax, f"{CERTIFIED}: the Lyapunov estimate's slice e_xv = v = 0 and the samples near it")
    fig.tight_layout()
    save(fig, out / "region_of_attraction.png", dpi=100)
    names.append("region_of_attraction.png")

    fig, axes = subplots(2, 2, figsize=(11, 8.5))
    for column, controller in enumerate(FULL):
        ax = axes[0, column]
        _scatter(ax, regions[("start pose", controller)])
        marks(ax, regions[("start pose", controller)])
        finish(ax, f"{controller} on the {TRAJECTORY} from its start pose")
        ax = axes[1, column]
        _scatter(ax, regions[("offsets", controller)], columns=(2, 3), size=8)
        ax.plot(0.0, 0.0, "k*", markersize=11, label="the start pose")
        finish(ax, f"{controller}: start position offsets (heading +-{HEADING_OFFSET:g} rad, tilt and rate as above)",
               "x offset [m]", "y offset [m]")
    fig.tight_layout()
    save(fig, out / "region_of_attraction_full.png", dpi=100)
    names.append("region_of_attraction_full.png")
    return names


def region_check(inputs, out: Path | None = None, samples: int = SAMPLES, seed: int = SEED,
                 say: Callable[[str], None] | None = None, certificate_samples=None, workers: int = WORKERS,
                 controllers: tuple[str, ...] = INNER + FULL, durations: dict | None = None,
                 build_dir: Path = BUILD_DIR) -> Check:
    """The configured theta(0) of ``[simulation]`` inside the sampled converging set of every
    controller (the families with `Family.gate`) and inside the sampled Lyapunov estimate of the LQR inner
    loop, and that estimate contradicted by no sample. Writes the plots (`plot`) to `out`.

    Parameters
    ----------
    inputs : VerifyInputs
    out : Path, optional
        Folder of the plots; none when omitted (or when `controllers` is not all of them).
    samples : int
        Per family and controller (`SAMPLES`).
    seed : int
    say : callable, optional
        Progress lines.
    certificate_samples : (directions, radii, validation), optional
        Default the module's.
    workers : int
        Processes for the sampled runs.
    controllers : tuple of str
        A subset of ``INNER + FULL`` to check (the tests' shortcut); the certificate is made when
        `CERTIFIED` is among them.
    durations : dict, optional
        Simulated time per loop, default `DURATIONS`.
    build_dir : Path
        Where the whole-run backend is compiled.

    Returns
    -------
    Check
        ``region-of-attraction``.
    """
    began = time.perf_counter()
    durations = DURATIONS | (durations or {})
    theta0 = inputs.scenarios.initial_theta
    regions = sampled_regions(inputs, samples, seed, say, workers, controllers, durations, build_dir)
    density = tuple(certificate_samples or (CERTIFICATE_DIRECTIONS, CERTIFICATE_RADII, CERTIFICATE_VALIDATION))
    cert = certificate(inputs, seed, *density) if CERTIFIED in controllers else None
    seconds = time.perf_counter() - began
    if say and cert is not None:
        say(f"verify: region of attraction: certificate from {cert.points} + {cert.validation} points; "
            f"{seconds:.1f} s in all")
    problems = []
    for (name, controller), region in regions.items():
        if region.family.gate and not abs(theta0) <= region.final.tilt:
            problems.append(f"{controller}: theta(0) = {theta0:g} outside the sampled converging set ({name}: "
                            f"every sample converged only below |theta(0)| = {region.final.tilt:.3g})")
    numbers = {"samples": samples, "seed": seed, "initial_theta": theta0, "tolerances": TOLERANCES,
               "durations": durations, "seconds": seconds, "families": {}}
    for (name, controller), region in regions.items():
        box = region.family.box
        entry = numbers["families"].setdefault(name, {"box": {"theta": box.theta, "theta_dot": box.theta_dot,
                                                              "position": box.position, "heading": box.heading}})
        entry[controller] = {"estimates": [vars(e) | {"wilson": list(e.wilson)} for e in region.estimates],
                             "outcomes": {lab: region.labels.count(lab) for lab in sorted(set(region.labels))},
                             "batch_seconds": region.seconds}
    in_set = contradicted = 0
    if cert is not None:
        mine = [r for (_, controller), r in regions.items() if controller == CERTIFIED]
        inside = [cert.contains(r.samples[:, 0], r.samples[:, 1]) for r in mine]
        in_set = sum(int(i.sum()) for i in inside)
        contradicted = sum(int(np.sum(i & np.array([lab != "converged" for lab in r.labels])))
                           for i, r in zip(inside, mine))
        if cert.reason:
            problems.append(f"{CERTIFIED}: no Lyapunov estimate ({cert.reason})")
        elif not cert.contains(theta0, 0.0)[0]:
            problems.append(f"{CERTIFIED}: theta(0) = {theta0:g} outside the sampled Lyapunov estimate (theta(0) <= "
                            f"{cert.tilt_at_rest():.3g} at rest)")
        if contradicted:
            problems.append(f"{CERTIFIED}: {contradicted} samples inside the sampled Lyapunov estimate did not "
                            "converge")
        numbers["certificate"] = {
            "c": cert.c, "caps": cert.caps, "tilt_at_rest": cert.tilt_at_rest(),
            "tilt_in_slice": cert.tilt_in_slice(), "tilt_anywhere": cert.tilt_anywhere(),
            "unsaturated_level": cert.unsaturated, "saturated_periods_bound": cert.saturated_periods,
            "spectral_radius": cert.spectral_radius, "points": cert.points, "validation": cert.validation,
            "validation_failures": cert.validation_failures, "yaw_drift": cert.yaw_drift,
            "local_points": cert.local_points, "local_failures": cert.local_failures,
            "samples_inside": in_set, "samples_inside_not_converged": contradicted, "P": cert.P.tolist(),
            "reason": cert.reason}
    lines = _report_lines(inputs, regions, cert, seed, density, durations, in_set, contradicted)
    complete = set(controllers) == set(INNER + FULL)
    plots = plot(regions, cert, theta0, Path(out)) if out is not None and complete else []
    gated = [r for r in regions.values() if r.family.gate]
    summary = "; ".join(problems) if problems else (
        f"theta(0) = {theta0:g} inside every sampled set (all samples converged below |theta(0)| = "
        + ", ".join(f"{r.final.tilt:.3g} {r.controller}" for r in gated) + ")"
        + (f" and the sampled Lyapunov estimate of {CERTIFIED} (theta(0) <= {cert.tilt_at_rest():.3g} at rest)"
           if cert is not None else ""))
    return Check("region-of-attraction",
                 "Region of attraction (beyond the paper): sampled, and a sampled Lyapunov estimate for the LQR",
                 not problems, summary, lines, numbers, plots)


def _report_lines(inputs, regions, cert: Certificate | None, seed, density, durations, in_set: int,
                  contradicted: int) -> list[str]:
    tol, n = TOLERANCES, len(next(iter(regions.values())).samples)
    lines = [f"{n} seeded uniform samples (seed {seed}) of the initial state per family and controller, each run "
             f"with the torque limit {inputs.control.torque_limit:g} N m per wheel ({inputs.control.anti_windup} "
             f"anti-windup), the failure criteria and the `{inputs.scenarios.motor}` motors of the settings "
             f"files: the inner loops at rest (v_d = omega_d = 0) for {durations['inner']:g} s, the full loops on "
             f"the {TRAJECTORY} from its start pose (plus offsets) for {durations['full']:g} s. Converged: not "
             f"failed, and at the end |theta| <= {tol['theta']:g} rad, |theta_dot| <= {tol['theta_dot']:g} rad/s "
             f"and |v - v_d| <= {tol['e_v']:g} m/s (inner) or a position error <= {tol['position']:g} m (full).",
             "", "| family | loop | theta(0) | theta_dot(0) | x, y offsets | heading offset | gates the verdict |",
             "|---|---|---|---|---|---|---|"]
    seen = {}
    for region in regions.values():
        seen.setdefault(region.family.name, region.family)
    lines += [f"| {f.name} | {f.loop} | +-{f.box.theta:.4g} rad | +-{f.box.theta_dot:g} rad/s | +-{f.box.position:g} m "
              f"| +-{f.box.heading:g} rad | {'yes' if f.gate else 'no'} |" for f in seen.values()]
    lines += ["", "Estimates: every sample with a smaller |theta(0)| (|theta_dot(0)|) converged up to the bracket, "
              "the smallest that did not (the box's half-width when all did); the estimate is the largest "
              "converged one below it. At n = N/4, N/2, N (prefixes of one seeded sequence) the gap between "
              "estimate and bracket and the Wilson 95 % interval of the converging fraction show how the "
              "uncertainty shrinks with the count.", "",
              "| family | controller | n | converged | Wilson 95 % | tilt estimate, bracket [rad] | "
              "rate estimate, bracket [rad/s] |", "|---|---|---|---|---|---|---|"]
    for region in regions.values():
        lines += [f"| {region.family.name} | {region.controller} | {e.n} | {e.converged} ({e.fraction:.3f}) | "
                  f"[{e.wilson[0]:.3f}, {e.wilson[1]:.3f}] | {e.tilt:.4f}, {e.tilt_bracket:.4f} | "
                  f"{e.rate:.3f}, {e.rate_bracket:.3f} |" for e in region.estimates]
    lines += ["", "Outcomes (all N):", ""] + [
        f"- {r.family.name}, {r.controller}: "
        + ", ".join(f"{lab} {r.labels.count(lab)}" for lab in sorted(set(r.labels))) for r in regions.values()]
    lines.append("")
    if cert is None:
        return lines
    if cert.reason:
        return lines + [f"**No Lyapunov estimate for {CERTIFIED}**: {cert.reason}."]
    directions, radii, validation = density
    near = regions.get(("near rest", CERTIFIED))
    caps = ", ".join(f"{k} {v:.4g}" for k, v in cert.caps.items())
    return lines + [
        f"Sampled Lyapunov estimate for {CERTIFIED} (no counterexample found by a random and a local search; "
        f"not a proof): V = z' P z, z = (e_xv, v, theta, theta_dot), P of "
        "J' P J - P = -(Q + K' R K) with J the Jacobian at rest of one control period of the generated "
        f"controller and RK4 plant (spectral radius {cert.spectral_radius:.6f}), Q, R, K of `[lqr]`. "
        f"**c = {cert.c:.4g}** (the smallest of: {caps}): theta(0) up to **{cert.tilt_at_rest():.4g} rad** at rest, "
        f"{cert.tilt_in_slice():.4g} rad in the slice e_xv = v = 0 (theta_dot free, where the samples are), "
        f"{cert.tilt_anywhere():.4g} rad anywhere in the set.", "",
        f"V fell over one period of the nonlinear loop at all {cert.points} ray points ({directions} directions "
        f"uniform in the P-metric x {radii} radii) up to c, and at {validation - cert.validation_failures} of "
        f"{validation} fresh points uniform in the set ({cert.validation} of them inside the final set): with 95 % "
        f"confidence the points where V does not fall fill at most {ZERO_FAILURE_FACTOR / max(cert.validation, 1):.2g} "
        f"of its volume. The local search then moved the {LOCAL_SEARCH_POINTS} points where V fell least towards "
        f"less decrease ({cert.local_points} points evaluated): {cert.local_failures} where V did not fall"
        + (" (c lowered below them)" if cert.local_failures else "") + ". Sampling, not a proof: a smaller pocket "
        "can be missed. Below V = "
        f"{cert.unsaturated:.4g} no torque is at its limit; above it the saturated law is what was sampled, and a "
        f"run from the set is at the limit for at most {cert.saturated_periods:.0f} periods "
        f"({cert.saturated_periods * inputs.control.dt:.3g} s, within the saturation_time), so no failure "
        f"criterion can end it. The yaw states stay at rest (largest drift {cert.yaw_drift:.1g}). Not covered: "
        "yaw offsets, parameter mismatch, the float32 controller, controller states other than at rest.", "",
        f"Against the samples: {in_set} samples of {CERTIFIED} lie in the estimate's slice and {contradicted} of them "
        "did not converge (the estimate must lie inside the sampled set)"
        + (f"; at rest it covers theta(0) up to {cert.tilt_at_rest():.3g} rad where every near-rest sample "
           f"converged up to {near.final.tilt:.3g} rad." if near is not None else "."), "",
        "No Lyapunov estimate for 2S-B or the 2-RASMC inner loop: their sign(s) and |s|^(1/2) terms have no "
        "derivative on the surface s = 0 where upright rest lies, so there is no linearization there (nor a "
        "quadratic V from one); the paper's own V of Theorems 1-5 are not quadratic, and r_hat is a growing "
        "state. They have the sampled estimate only."]

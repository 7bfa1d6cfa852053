"""Runs with the vehicle's loop (firmware/src/twip_loop.c): a raw sensor frame in, motor duties out.

The loop is the firmware's C (frame cleaning, the generated float32 estimators with the ranges' chi-square
gate, the generated float32 law, the torque-to-duty map), compiled on the host with the model's double
plant (simulation/loop/loop_run.c). Two paths run it on one `Run`:

- `LoopRunner.per_step`: the reference. Each period Python reads the sensor models
  (`twip.simulation.sensing.sensor_models.Sensors`, seeded), hands the frame to one C call of the loop,
  turns its duties into the motors' torques at the true shaft speeds and integrates the plant by RK4 on
  the C plant (`CBackend.xdot`).
- `LoopRunner.whole_run`: the same in one C call: the sensor models in C, their noise drawn beforehand by
  the Python models' own generators in their own order (`draw_noise`), so the run is the per-step path's
  bit for bit (tests/test_loop_run.py), at a C run's speed.

The experiment's runs with an estimator set call `whole_run` (`experiment_loop_run`); the emulated MCU
runs the same loop (`twip.simulation.mcu.pil.PilLoop`).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...params import PhysicalParams
from ...params.names import (
    COMBINATIONS,
    STATE_NAMES,
    ControllerState,
    Diagnostic,
    Gain,
    Reference,
    State,
    Torque,
)
from ...params.sensors import SensorSettings
from ..sensing.observers import INITIAL_STD, INITIAL_THETA_STD, estimator_gains
from ..sensing.sensor_models import Sensors
from .backends import GENERATED_DIR, CBackend
from .closed_loop import LOG_NAMES, Run, RunLog, Saturation, estimate_names, rk4
from .failure import FAILURE_KINDS, failure_text
from .host_build import compile_shared
from .whole_run import reference_table

SOURCE = Path(__file__).resolve().with_name("loop_run.c")
FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
#: The loop's estimator sets by name (twip_loop_estimators_t).
ESTIMATOR_SETS = {"paper": 1, "least_squares": 2, "kalman": 3}
#: The encoders' counters as the loop reads them: a 16-bit timer, unwrapped in the loop.
COUNTER_BITS = 16
#: Frame checks: a range beyond this is not a range [m]; |gyro| at the MPU-6050's +-250 deg/s full scale
#: (its default range, register GYRO_CONFIG) is saturated; |accel| beyond its +-2 g; a gyro axis repeating
#: exactly for this many new samples is stuck (its noise, 0.11 deg/s per sample, is 15 of its 0.0076 deg/s
#: steps: 50 repeats never happen); a wheel turns at most this many counts in a period (3x the no-load speed).
RANGE_MAX = 50.0
GYRO_RANGE = math.radians(250.0)
ACCEL_RANGE = 2 * 9.80665
STUCK_SAMPLES = 50
#: A torque at its limit for more periods than this is a fault of the runtime (TWIP_CTRL_SATURATION_HELD):
#: one second, the study's failure criterion.
SATURATION_PERIODS = 1000


def _max_counts(sensor_settings: SensorSettings, no_load_speed: float, dt: float) -> int:
    return int(math.ceil(3 * no_load_speed * dt * sensor_settings.encoders.counts_per_revolution / (2 * math.pi))) + 2


@dataclass(frozen=True)
class LoopSettings:
    """Everything `twip_loop_init` takes, as the flat arrays of `twip_loop_host_init`."""

    reals: np.ndarray     # float32
    integers: np.ndarray  # int32

    @classmethod
    def of_run(cls, run: Run, estimator: str, sensor_settings: SensorSettings, params: PhysicalParams,
               measurement_limit: np.ndarray | None = None, position_crossover: float = 0.0) -> LoopSettings:
        """The loop of `run` (its controller, gains, motor and initial state) with `estimator`'s set; with
        `position_crossover` [Hz] > 0 (``paper``, ``least_squares``) its (x, y) the encoders' dead reckoning
        blended with the fixes at that first-order crossover (twip.experiment.estimator_sets.SmoothedPosition's
        blend, in the loop)."""
        if estimator not in ESTIMATOR_SETS:
            raise ValueError(f"estimator set '{estimator}': the loop runs one of {', '.join(ESTIMATOR_SETS)}")
        if run.motor is None:
            raise ValueError("the loop drives DC motors: the run needs a motor (stall torque, no-load speed)")
        suffix = run.controller.removeprefix("control_")
        if suffix not in COMBINATIONS:
            raise ValueError(f"controller '{run.controller}': not a generated law")
        dt, p = run.dt, params.values
        gains = np.array(run.gains, dtype=float)
        from ...codegen.emit_firmware import FIRMWARE_FORMS  # the forms the firmware's laws fix
        for name, value in FIRMWARE_FORMS.items():
            if gains[Gain[name]] != value:
                raise ValueError(f"the firmware's laws compute {name} = {value:g}; the run's gains hold "
                                 f"{gains[Gain[name]]:g}")
        k = estimator_gains(sensor_settings, params, dt)
        limit = np.full(len(State), 1e4) if measurement_limit is None else np.asarray(measurement_limit, float)
        if measurement_limit is None:
            limit[State.theta] = math.pi / 2
        torque_limit = float(gains[Gain.torque_limit])
        x0 = np.array(run.initial_state, dtype=float)
        reals = np.concatenate([
            gains, [torque_limit if math.isfinite(torque_limit) else 1e6], limit, x0,
            np.array(sensor_settings.uwb.anchors, dtype=float).reshape(-1), [sensor_settings.uwb.tag_height, p["r"]],
            [p["r"], p["D"]], k["complementary"], k["kalman"], k["odometry"], k["ekf"], k["gate"],
            [INITIAL_THETA_STD**2, 0.0, sensor_settings.imu.gyro_bias**2], np.square(INITIAL_STD),
            [RANGE_MAX, GYRO_RANGE, ACCEL_RANGE, run.motor[0], run.motor[1], 2 * math.pi * position_crossover * dt]])
        integers = [list(COMBINATIONS).index(suffix), ESTIMATOR_SETS[estimator], SATURATION_PERIODS, COUNTER_BITS,
                    STUCK_SAMPLES, _max_counts(sensor_settings, run.motor[1], dt)]
        return cls(np.ascontiguousarray(reals, np.float32), np.ascontiguousarray(integers, np.int32))


class _RunConfig(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in ("n_steps", "substeps", "log_every", "n_uwb", "n_imu")] + [
        ("dt", ctypes.c_double), ("h", ctypes.c_double), ("motor", ctypes.c_double * 2),
        ("fall_angle", ctypes.c_double), ("speed_limit", ctypes.c_double), ("saturation_time", ctypes.c_double),
        ("anchors", ctypes.c_double * 12)] + [(name, ctypes.c_double) for name in (
            "tag_height", "imu_height", "r", "D", "g", "uwb_period", "imu_period", "slack", "range_noise",
            "outlier_probability", "dropout_probability", "gyro_std", "accel_std", "walk", "counts_per_revolution")]


class _Result(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in ("failure", "steps", "logged", "periods_at_limit", "episodes",
                                                  "uwb_logged")] + [
        ("failed_at", ctypes.c_double), ("longest", ctypes.c_double)]


def _double(array: np.ndarray):
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _float(array: np.ndarray):
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_float))


def draw_noise(sensor_settings: SensorSettings, params: PhysicalParams, seed: int, n_uwb: int, n_imu: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """The draws `Sensors(sensor_settings, params, seed)` makes, in its generators' order, for `n_uwb` range
    updates and `n_imu` IMU samples: (uwb (n_uwb, 16): per update normal (4), uniform (4), exponential (4,
    scaled by the outliers' mean bias), uniform (4), as `UwbRanging.measure` draws them; imu (6 + 9 n_imu):
    the gyro's and accelerometer's biases (scaled), then per sample the gyro's, accelerometer's and the bias
    walk's normals, as `Imu.__init__` and `Imu.measure` draw them)."""
    uwb_seed, imu_seed = np.random.SeedSequence(seed).spawn(2)
    uwb, imu = sensor_settings.uwb, sensor_settings.imu
    rng = np.random.default_rng(uwb_seed)
    rows = np.empty((n_uwb, 16))
    for row in rows:
        row[:4] = rng.standard_normal(4)
        row[4:8] = rng.random(4)
        row[8:12] = rng.exponential(uwb.outlier_bias, 4)
        row[12:] = rng.random(4)
    rng = np.random.default_rng(imu_seed)
    biases = np.concatenate([imu.gyro_bias * rng.standard_normal(3), imu.accel_bias * rng.standard_normal(3)])
    return rows, np.concatenate([biases, rng.standard_normal(9 * n_imu)])


class LoopRunner:
    """The loop of one model on the host, run per step or whole (see the module docstring).

    Parameters
    ----------
    model : {"derived", "paper"}
    build_dir : Path
        Where the library is compiled (once per content).
    generated : Path
        The folder of generated code.
    """

    def __init__(self, model: str, build_dir: Path, generated: Path = GENERATED_DIR):
        self.model = model
        folder = Path(generated) / model
        firmware = folder / "firmware"
        macro = f"TWIP_{model.upper()}_FW"
        depends = (*sorted(firmware.glob("*.[ch]")), folder / f"twip_{model}_param.c", folder / f"twip_{model}_param.h",
                   *sorted((FIRMWARE / "include").glob("*.h")), FIRMWARE / "src" / "twip_ctrl.c",
                   FIRMWARE / "src" / "twip_loop.c", FIRMWARE / "src" / "twip_loop_flat.c")
        library = compile_shared(SOURCE, Path(build_dir), False, defines=(
            f"TWIP_RUN_MODEL={model}", f'TWIP_CTRL_MODEL_HEADER="twip_{model}_fw.h"', f"TWIP_CTRL_MODEL_MACRO={macro}"),
            include_dirs=(folder, firmware, FIRMWARE / "include", FIRMWARE / "src"), depends=depends)
        self._dll = dll = ctypes.CDLL(str(library))
        dll.twip_loop_host_size.restype = ctypes.c_int
        dll.twip_loop_host_init.restype = ctypes.c_int
        dll.twip_loop_whole_run.restype = ctypes.c_int
        dll.twip_loop_host_rejected.restype = ctypes.c_uint32
        self._size = dll.twip_loop_host_size()
        self._plant = CBackend(model, build_dir, generated)

    def loop(self, settings: LoopSettings) -> HostLoop:
        """A loop set up with `settings` (ValueError naming the status when init refuses them)."""
        return HostLoop(self._dll, self._size, settings)

    def per_step(self, run: Run, estimator: str, sensor_settings: SensorSettings, params: PhysicalParams,
                 seed: int, settings: LoopSettings | None = None, loop=None) -> LoopLog:
        """`run` with the loop of `estimator` and the sensors of `seed`, stepped from Python: the reference.
        `loop`, set up with the same settings, runs in place of the host's (e.g. a
        `twip.simulation.mcu.pil.PilLoop`: the loop on the emulated MCU, sensors and plant here)."""
        settings = settings or LoopSettings.of_run(run, estimator, sensor_settings, params)
        loop = self.loop(settings) if loop is None else loop
        sensors = Sensors(sensor_settings, params, seed)
        dt, n_steps, every, h = run.dt, int(round(run.duration / run.dt)), _every(run), run.dt / run.substeps
        x = np.array(run.initial_state, dtype=float)
        p_plant = np.array(run.nominal_parameters if run.plant_parameters is None else run.plant_parameters, float)
        motor = np.array(run.motor, dtype=float)
        xdot = self._plant.xdot
        applied = np.zeros(len(Torque))
        rows = {key: [] for key in ("time", "state", "reference", "torques", "duty", "estimate", "controller_state",
                                    "faults")}
        held = longest = 0.0
        periods_at_limit = episodes = steps = 0
        failed_at = failure = None
        for n in range(n_steps):
            steps += 1
            t = n * dt
            r = run.reference(t)
            readings = sensors.read(t, x, xdot(x, applied, p_plant))
            duty, tau, x_hat, c, faults = loop.step(readings, r)
            u = motor_torques(motor, x, p_plant, duty)
            at_limit = abs(duty[0]) >= 1.0 or abs(duty[1]) >= 1.0 or bool(faults & 0x10)
            if at_limit:
                episodes += held == 0.0
                held += dt
                periods_at_limit += 1
                longest = max(longest, held)
            else:
                held = 0.0
            if n % every == 0:
                for key, value in zip(rows, (t, x, r, u, duty, x_hat, c, faults)):
                    rows[key].append(np.array(value, dtype=np.uint32 if key == "faults" else float))
            applied = u
            for _ in range(run.substeps):
                x = rk4(xdot, x, u, p_plant, h)
            kind = _failure(run, x, held)
            if kind:
                failed_at, failure = t + dt, failure_text(run.failure, FAILURE_KINDS[kind - 1])
                break
        arrays = {key: np.array(value) for key, value in rows.items()}
        saturation = Saturation(periods_at_limit / max(1, steps), longest, episodes)
        return LoopLog.of(arrays, failed_at, failure, saturation, x, loop.rejected)

    def whole_run(self, run: Run, estimator: str, sensor_settings: SensorSettings, params: PhysicalParams,
                  seed: int, settings: LoopSettings | None = None) -> LoopLog:
        """`run` as `per_step` runs it, in one C call (the sensor models in C on the same draws)."""
        settings = settings or LoopSettings.of_run(run, estimator, sensor_settings, params)
        loop = self.loop(settings)
        dt, n_steps, every = run.dt, int(round(run.duration / run.dt)), _every(run)
        uwb, imu = sensor_settings.uwb, sensor_settings.imu
        n_uwb, n_imu = int(run.duration * uwb.rate_hz) + 2, int(run.duration * imu.sample_rate) + 2
        uwb_noise, imu_noise = draw_noise(sensor_settings, params, seed, n_uwb, n_imu)
        p = params.values
        config = _RunConfig(n_steps=n_steps, substeps=run.substeps, log_every=every, n_uwb=n_uwb, n_imu=n_imu, dt=dt,
                            h=dt / run.substeps, fall_angle=run.failure.fall_angle,
                            speed_limit=run.failure.speed_limit, saturation_time=run.failure.saturation_time,
                            tag_height=uwb.tag_height, imu_height=imu.mount_height, r=p["r"], D=p["D"], g=p["g"],
                            uwb_period=1.0 / uwb.rate_hz, imu_period=1.0 / imu.sample_rate, slack=1e-9,
                            range_noise=uwb.range_noise, outlier_probability=uwb.outlier_probability,
                            dropout_probability=uwb.dropout_probability,
                            gyro_std=imu.gyro_noise_density * np.sqrt(imu.sample_rate / 2),
                            accel_std=imu.accel_noise_density * np.sqrt(imu.sample_rate / 2),
                            walk=imu.gyro_bias_random_walk * np.sqrt(1.0 / imu.sample_rate),
                            counts_per_revolution=float(sensor_settings.encoders.counts_per_revolution))
        config.motor[:] = [float(v) for v in run.motor]
        config.anchors[:] = [float(v) for v in np.array(uwb.anchors, dtype=float).reshape(-1)]
        times = np.arange(n_steps) * dt
        table = np.ascontiguousarray(reference_table(run.reference, times) if n_steps
                                     else np.zeros((0, len(Reference))), dtype=float)
        rows = -(-n_steps // every)
        logs = {"time": np.zeros(rows), "state": np.zeros((rows, len(State))),
                "reference": np.zeros((rows, len(Reference))), "torques": np.zeros((rows, len(Torque))),
                "duty": np.zeros((rows, len(Torque))), "estimate": np.zeros((rows, len(State))),
                "controller_state": np.zeros((rows, len(ControllerState)))}
        faults = np.zeros(rows, np.uint32)
        uwb_log = np.zeros((n_uwb, 7))
        x0 = np.ascontiguousarray(run.initial_state, dtype=float)
        plant = np.ascontiguousarray(run.nominal_parameters if run.plant_parameters is None else run.plant_parameters,
                                     dtype=float)
        final, result = np.zeros(len(State)), _Result()
        status = self._dll.twip_loop_whole_run(
            ctypes.byref(config), loop.state, _double(x0), _double(table), _double(plant), _double(uwb_noise),
            _double(imu_noise), *(_double(logs[key]) for key in logs),
            faults.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), _double(uwb_log), _double(final),
            ctypes.byref(result))
        if status != 0:
            raise ValueError(f"loop_run.c: the run ran out of drawn noise (status {status})")
        n = result.logged
        arrays = {key: value[:n] for key, value in logs.items()} | {"faults": faults[:n]}
        failure = failure_text(run.failure, FAILURE_KINDS[result.failure - 1]) if result.failure else None
        saturation = Saturation(result.periods_at_limit / max(1, result.steps), result.longest, result.episodes)
        out = LoopLog.of(arrays, None if not result.failure else float(result.failed_at), failure, saturation, final,
                         loop.rejected)
        out.uwb = uwb_log[:result.uwb_logged]
        return out


def _every(run: Run) -> int:
    return max(1, int(round(run.log_period / run.dt)))


def _failure(run: Run, x: np.ndarray, held: float) -> int:
    """whole_run.c's failure code (0: none) of the state after a period."""
    if not np.all(np.isfinite(x)):
        return 1
    if abs(x[State.theta]) > run.failure.fall_angle:
        return 2
    if abs(x[State.v]) > run.failure.speed_limit:
        return 3
    return 4 if held > run.failure.saturation_time else 0


def motor_torques(motor: np.ndarray, x: np.ndarray, p: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """The DC motors' torques for `duty` at the plant's true shaft speeds (twip.derivation.dc_motor), in the
    operation order of loop_run.c's ``twip_loop_motor_torques``."""
    r, D = p[3], p[8]
    speeds = ((x[5] - x[3] * D / 2.0) / r - x[7], (x[5] + x[3] * D / 2.0) / r - x[7])
    return np.array([motor[0] * (float(duty[i]) - speeds[i] / motor[1]) for i in range(2)])


class HostLoop:
    """One `twip_loop_t` on the host: `step(readings, reference)` -> (duty, tau, x_hat, c, faults)."""

    def __init__(self, dll, size: int, settings: LoopSettings):
        self._dll = dll
        self._buffer = ctypes.create_string_buffer(size)
        self.state = ctypes.cast(self._buffer, ctypes.c_void_p)
        self._out = np.zeros(4 + len(State), np.float32)
        self._c = np.zeros(len(ControllerState), np.float32)
        self._faults = ctypes.c_uint32()
        self._reals, self._integers = settings.reals, settings.integers   # held: the loop keeps pointers
        status = dll.twip_loop_host_init(self.state, _float(self._reals),
                                         self._integers.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)))
        if status != 0:
            raise ValueError(f"twip_loop_init refused the settings: status {status} (twip_ctrl_status_t)")

    @property
    def rejected(self) -> int:
        """Ranges the gate left out since the reset (twip_loop_t::rejected)."""
        return int(self._dll.twip_loop_host_rejected(self.state))

    def step(self, readings, reference) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """One period of `twip_loop_step` on a `SensorReadings` and a reference (7,)."""
        ranges = np.ascontiguousarray(readings.ranges, np.float32)
        gyro = np.ascontiguousarray(readings.gyro, np.float32)
        accel = np.ascontiguousarray(readings.accel, np.float32)
        counts = np.ascontiguousarray(np.asarray(readings.counts, np.int64) & 0xFFFFFFFF, np.uint32)
        r = np.ascontiguousarray(reference, np.float32)
        return self.step_frame(ranges, bool(readings.uwb_new), gyro, accel, bool(readings.imu_new), counts, r)

    def step_frame(self, ranges, uwb_new, gyro, accel, imu_new, counts, reference):
        """One period on a frame's fields (float32 arrays, uint32 counts)."""
        self._dll.twip_loop_host_step(self.state, _float(ranges), ctypes.c_uint32(int(uwb_new)), _float(gyro),
                                      _float(accel), ctypes.c_uint32(int(imu_new)),
                                      counts.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), _float(reference),
                                      _float(self._out), _float(self._c), ctypes.byref(self._faults))
        out = self._out.astype(float)
        return out[:2], out[2:4], out[4:], self._c.astype(float), int(self._faults.value)


#: Diagnostics a loop run's log has though the firmware's laws output none: every law keeps this
#: period's v_d and omega_d in its next state, for the next period's backward differences
#: (``v_d_prev``, ``omega_d_prev``: `twip.derivation.control_laws.control_law`).
KEPT_IN_STATE = {Diagnostic.v_d: ControllerState.v_d_prev, Diagnostic.omega_d: ControllerState.omega_d_prev}


@dataclass
class LoopLog:
    """A loop run's log: a `RunLog` (diagnostics NaN: the firmware's laws have none, but ``saturated``
    from the fault flags and v_d and omega_d from the controller's state, `KEPT_IN_STATE`), the duties,
    the fault flags of each logged period and the ranges the gate rejected; `whole_run`'s also each range
    update (`uwb`, (n, 7): t, the four ranges as the loop got them (NaN: dropped), the tilt and heading it
    estimated then), what the vehicle records (`twip.experiment.metrics.recorded_fixes`)."""

    log: RunLog
    duty: np.ndarray
    faults: np.ndarray
    rejected: int
    uwb: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))

    @classmethod
    def of(cls, arrays: dict, failed_at, failure, saturation: Saturation, final: np.ndarray, rejected: int) -> LoopLog:
        n = len(arrays["time"])
        names = LOG_NAMES | {"estimate": estimate_names(STATE_NAMES)}
        shape = {"state": len(State), "reference": len(Reference), "torques": 2, "estimate": len(State),
                 "controller_state": len(ControllerState), "duty": 2}
        arrays = {key: (value.reshape(n, shape[key]) if key in shape else value) for key, value in arrays.items()}
        diagnostics = np.full((n, len(Diagnostic)), np.nan)
        diagnostics[:, Diagnostic.saturated] = (arrays["faults"] & 0x10) > 0 if n else 0.0
        for diagnostic, slot in KEPT_IN_STATE.items():
            diagnostics[:, diagnostic] = arrays["controller_state"][:, slot]
        log = RunLog(time=arrays["time"], state=arrays["state"], reference=arrays["reference"],
                     torques=arrays["torques"], diagnostics=diagnostics, controller_state=arrays["controller_state"],
                     names=names, failed_at=failed_at, failure=failure, saturation=saturation, final_state=final,
                     estimate=arrays["estimate"])
        return cls(log, arrays["duty"], arrays["faults"], rejected)


def experiment_loop_run(settings, estimator: str, seed: int, duration: float | None = None, control=None,
                        substeps: int | None = None) -> Run:
    """The experiment's run of `estimator` (experiment/experiment_runs.experiment_run's, without the Python
    observer): the circle from the file's start pose and rates, for `LoopRunner.whole_run` with `seed`.

    Parameters
    ----------
    settings : twip.params.experiment.ExperimentSettings
    estimator : str
        A set of `ESTIMATOR_SETS`.
    seed : int
        Not used here (the sensors' seed is `whole_run`'s); kept so that a caller passes a job's fields.
    duration : float, optional
        [s]; default the trajectory's.
    control : ControlSettings, optional
        Default ``settings.control``.
    substeps : int, optional
        RK4 steps per control period; default the scenario file's.
    """
    import dataclasses

    from ..scenarios.scenario_runs import trajectory_run

    control = settings.control if control is None else control
    scenarios = dataclasses.replace(settings.scenarios, initial_theta=settings.initial_theta)
    run = trajectory_run(settings.trajectory, settings.controller, control.vector(), settings.params, scenarios,
                         duration)
    x0 = np.array(run.initial_state)
    x0[State.v], x0[State.omega] = settings.initial_v, settings.initial_omega
    return dataclasses.replace(run, initial_state=x0, substeps=run.substeps if substeps is None else substeps)

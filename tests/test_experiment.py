"""Section 6 in simulation (twip.experiment) and the closed loop's observer hook.

The pipeline runs once per module on a short experiment file (2 s runs, two replicas): the true-state
set and one estimator set.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re

import numpy as np
import pytest

from twip.cli import main
from twip.experiment import load_experiment
from twip.experiment.experiment_report import verdict
from twip.experiment.metrics import PAPER_FIGURES, PaperFigure, settling_within
from twip.params import ParamsError
from twip.params.experiment import DEFAULT_EXPERIMENT_PATH
from twip.simulation import CBackend, NumpyBackend, scenario_run, simulate
from twip.simulation.loop.closed_loop import TrueState

#: Figures recomputed here from the saved logs differ from the pipeline's only by the order of the
#: floating-point operations (sums of a few hundred samples).
RECOMPUTED_RTOL = 1e-12
#: The estimate column of a biased observer is x + bias, up to the rounding of that one addition.
BIAS_ATOL = 1e-12
#: A 5 cm bias in the position the controller sees moves the vehicle by centimetres within 1 s; this is
#: a floor far below that and far above rounding.
MOVED_AT_LEAST = 1e-3

#: The estimator set the pipeline test runs beside the true state.
NOISY_SET = "paper"
DURATION = 2.0


def _experiment_text(**changes: str) -> str:
    """The shipped experiment file with absolute paths of the files it names, and `changes` (line
    start -> the whole new line)."""
    text = DEFAULT_EXPERIMENT_PATH.read_text()
    folder = DEFAULT_EXPERIMENT_PATH.parent
    for name in ("params", "control", "scenarios"):
        relative = re.search(rf'^{name} = "([^"]+)"', text, re.M)[1]
        changes.setdefault(name, f'{name} = "{(folder / relative).as_posix()}"')
    for start, line in changes.items():
        text, count = re.subn(rf"^{re.escape(start)} = .*$", lambda _, line=line: line, text, count=1, flags=re.M)
        assert count == 1, start
    return text


@pytest.fixture(scope="module")
def short_file(tmp_path_factory):
    sets = ["true", NOISY_SET]
    adaptation_set = NOISY_SET
    path = tmp_path_factory.mktemp("experiment") / "short.toml"
    text = _experiment_text(**{
        "estimators": "estimators = [" + ", ".join(f'"{s}"' for s in sets) + "]",
        "replicas": "replicas = 2", "duration": f"duration = {DURATION}",   # the circle's (the first duration)
        "estimator": f'estimator = "{adaptation_set}"', "remedies": 'remedies = ["none", "leakage"]'})
    path.write_text(text.replace("duration = 600.0", f"duration = {DURATION}"))
    return path


@pytest.fixture(scope="module")
def pipeline(short_file, tmp_path_factory, host_build):
    out = tmp_path_factory.mktemp("experiment-out")
    status = main(["experiment", "--experiment", str(short_file), "--out", str(out), "--build-dir", str(host_build)])
    assert status == 0
    return out


def _figures(out):
    with open(out / "figures.csv", newline="") as handle:
        return {(row["run"], row["source"], row["figure"]): row["value"] for row in csv.DictReader(handle)}


def test_the_pipeline_writes_every_output(pipeline):
    report = (pipeline / "report.md").read_text()
    sets = ["true", NOISY_SET]
    for name in sets:
        assert (pipeline / f"fig15_{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (pipeline / "runs" / f"{name}-1.npz").is_file()
        assert f"## Estimator set `{name}`" in report
    assert (pipeline / "r_hat.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for figure in PAPER_FIGURES:   # the paper's figures, each in the report
        assert f"{figure.value:g}" in report, figure.key
    assert "world frame" in report and "## r_hat under sensor noise" in report


def test_the_figures_are_those_of_the_logged_run(pipeline):
    figures = _figures(pipeline)
    log = np.load(pipeline / "runs" / "true-0.npz")
    names = {group: list(log[f"{group}_names"]) for group in ("state", "reference")}
    state, reference = log["state"], log["reference"]
    e_x = reference[:, names["reference"].index("x_r")] - state[:, names["state"].index("x")]
    e_y = reference[:, names["reference"].index("y_r")] - state[:, names["state"].index("y")]
    theta = state[:, names["state"].index("theta")]
    expected = {"max_e_x": np.abs(e_x).max(), "max_e_y": np.abs(e_y).max(),
                "rms_e_x": math.sqrt(np.sum(e_x ** 2) / len(e_x)), "rms_e_y": math.sqrt(np.sum(e_y ** 2) / len(e_y)),
                "within_pct": 100.0 * np.count_nonzero(e_x ** 2 + e_y ** 2 <= 0.1 ** 2) / len(e_x),
                "max_abs_tilt": np.degrees(np.abs(theta).max())}
    for key, value in expected.items():
        assert float(figures[("true-0", "state", key)]) == pytest.approx(value, rel=RECOMPUTED_RTOL), key
    assert len(e_x) == round(DURATION / 0.01)


def test_the_r_hat_runs_are_measured(pipeline):
    figures = _figures(pipeline)
    log = np.load(pipeline / "runs" / "r_hat-none.npz")
    r_hat2 = log["controller_state"][:, list(log["controller_state_names"]).index("r_hat2")]
    assert float(figures[("r_hat-none", "r_hat", "r_hat2_final")]) == r_hat2[-1]
    assert np.all(np.diff(r_hat2) >= 0)   # (27) as printed: r_hat never decreases
    assert ("r_hat-leakage", "r_hat", "r_hat2_rate") in figures
    assert ("r_hat-none-twin", "r_hat", "r_hat2_final") in figures


def test_an_estimator_set_feeds_the_controller_an_estimate(pipeline):
    log = np.load(pipeline / "runs" / f"{NOISY_SET}-0.npz")
    assert log["estimate"].shape == log["state"].shape
    assert not np.array_equal(log["estimate"], log["state"])
    assert np.all(np.isfinite(log["estimate"]))
    report = (pipeline / "report.md").read_text()
    assert "## Like with like: the paper's recorded errors beside ours" in report
    # the set's row of the like-with-like table, with how many of its runs fell when some did
    assert re.search(rf"^\| {NOISY_SET}( \(\d of \d runs fell: not comparable\))? \| UWB-recorded \|", report, re.M)
    assert "not like with like" in report
    assert "## The paper's set: what its fall depends on" in report and "range noise 2 cm" in report
    assert "## Latency: the torques late by whole control periods" in report
    assert "Each remedy once more on the true state" in report
    figures = _figures(pipeline)
    assert (f"{NOISY_SET}-0", "uwb_recorded", "rms_e_x") in figures
    assert ("r_hat-true-none", "r_hat", "r_hat2_final") in figures


# --- the observer hook of the closed loop ---------------------------------------------------------------

@pytest.fixture(scope="module")
def backend(host_build):
    return CBackend("derived", host_build)


@pytest.fixture(scope="module")
def short_run():
    return scenario_run("circle", "2S-B", duration=0.5)


class Biased:
    """Sees the position `bias` away from where it is."""

    def __init__(self, bias):
        self.bias = np.asarray(bias, dtype=float)

    def reset(self, x0):
        pass

    def estimate(self, t, x, xdot):
        return x + self.bias


class Recording(TrueState):
    """The true state, keeping what the loop handed it."""

    def __init__(self):
        self.resets, self.calls = [], []

    def reset(self, x0):
        self.resets.append(np.array(x0))

    def estimate(self, t, x, xdot):
        self.calls.append((t, np.array(x), np.array(xdot)))
        return super().estimate(t, x, xdot)


def test_the_true_state_observer_changes_nothing(short_run, backend):
    plain = simulate(short_run, backend)
    observed = simulate(dataclasses.replace(short_run, observer=TrueState()), backend)
    for group in ("time", "state", "reference", "torques", "diagnostics", "controller_state", "final_state"):
        assert np.array_equal(getattr(plain, group), getattr(observed, group)), group
    assert plain.estimate is None and np.array_equal(observed.estimate, observed.state)
    assert observed.column("theta_hat") is not None


def test_a_biased_estimate_moves_the_vehicle(short_run, backend):
    bias = np.zeros(8)
    bias[1] = 0.05   # y seen 5 cm off
    plain = simulate(short_run, backend)
    biased = simulate(dataclasses.replace(short_run, observer=Biased(bias)), backend)
    assert np.max(np.abs(biased.column("y") - plain.column("y"))) > MOVED_AT_LEAST
    np.testing.assert_allclose(biased.estimate - biased.state, np.broadcast_to(bias, biased.state.shape),
                               rtol=0, atol=BIAS_ATOL)


def test_the_observer_gets_the_state_and_its_rate(short_run):
    backend = NumpyBackend("derived")
    observer = Recording()
    run = dataclasses.replace(short_run, duration=0.005, log_period=0.001, observer=observer)
    log = simulate(run, backend)
    assert len(observer.resets) == 1 and np.array_equal(observer.resets[0], run.initial_state)
    p = run.nominal_parameters
    previous = np.zeros(2)
    for n, (t, x, xdot) in enumerate(observer.calls):
        assert t == log.time[n] and np.array_equal(x, log.state[n])
        assert np.array_equal(xdot, backend.xdot(x, previous, p))   # zeros at the start, then the last torques
        previous = log.torques[n]


def test_the_whole_run_backend_runs_an_observed_run_step_by_step(short_run, host_build, backend):
    from twip.simulation.loop.whole_run import WholeRunBackend

    run = dataclasses.replace(short_run, observer=TrueState())
    whole = simulate(run, WholeRunBackend("derived", host_build))
    assert whole.estimate is not None
    assert np.array_equal(whole.state, simulate(run, backend).state)


def test_a_log_with_an_estimate_saves_it(short_run, backend, tmp_path):
    log = simulate(dataclasses.replace(short_run, duration=0.05, observer=TrueState()), backend)
    saved = np.load(log.save(tmp_path / "run.npz"))
    assert np.array_equal(saved["estimate"], log.estimate) and saved["estimate_names"][6] == "theta_hat"


# --- the experiment file --------------------------------------------------------------------------------

def test_the_shipped_file_has_the_section_6_gains():
    settings = load_experiment()
    sliding, backstepping = settings.control.gains["sliding"], settings.control.gains["backstepping"]
    assert (sliding["c_1"], sliding["c_2"], sliding["c_3"], sliding["alpha"]) == (5.0, 0.4, 4.0, 4.0)
    assert (sliding["k_1"], sliding["k_2"], sliding["k_3"], sliding["k_4"]) == (5.0, 12.0, 10.0, 15.0)
    assert sliding["gamma_1"] == sliding["gamma_2"] == pytest.approx(1 / 3, rel=1e-15)
    assert tuple(backstepping.values()) == (0.8, 0.8, 20.0, 5.0)
    assert settings.control.torque_limit > 0 and settings.trajectory.duration == 30.0
    assert settings.adaptation_duration == 600.0


@pytest.mark.parametrize(("start", "line", "key"), [
    ("gamma_1", "gamma_1 = -1.0", "gains.sliding.gamma_1"),
    ("lambda_1", "lambda_1 = \"fast\"", "gains.backstepping.lambda_1"),
    ("estimators", 'estimators = ["true", "oracle"]', "experiment.estimators"),
    ("omega_r", "omega_r = 0.6", "trajectory.omega_r"),
    ("replicas", "replicas = 1", "experiment.replicas"),
    ("actuator_limits", "actuator_limits = 1", "experiment.actuator_limits"),
    ("remedies", 'remedies = ["none", "clamp"]', "adaptation.remedies"),
    ("c_1", "c_one = 5.0", "gains.sliding.c_one"),
    ("computation", "computation = -1", "latency.computation"),
    ("uwb", "uwb = -0.1", "latency.uwb"),
    ("params", 'params = "nope.toml"', "experiment.params"),   # was the parameter file's own message
])
def test_a_bad_entry_is_named(tmp_path, start, line, key):
    path = tmp_path / "bad.toml"
    path.write_text(_experiment_text(**{start: line}))
    with pytest.raises(ParamsError) as error:
        load_experiment(path)
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{path}: key '{key}'"), message


def test_a_bad_file_stops_the_command(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_experiment_text(c_2="c_2 = -0.4"))
    assert main(["experiment", "--experiment", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "gains.sliding.c_2" in error and "in [0, 1e6]" in error
    assert not (tmp_path / "out").exists()


# --- verdicts and the settling time ---------------------------------------------------------------------

def test_a_verdict_weighs_the_difference_against_the_floor():
    about = PaperFigure("rms_e_x", "RMS e_x", "m", 0.1, "about")
    assert verdict(about, 0.105, 0.01) == "no measurable difference"
    assert verdict(about, 0.2, 0.01) == "larger by 0.1 m"   # the difference, not a ratio
    assert verdict(about, 0.115, 0.01, margin=0.02) == "no practical difference"
    more = PaperFigure("within_pct", "share", "%", 80.0, "more than")
    assert (verdict(more, 90, 1), verdict(more, 70, 1), verdict(more, 80.5, 1)) == \
        ("holds", "does not hold", "within the noise floor")
    within = PaperFigure("max_abs_tilt", "tilt", "deg", 1.5, "within")
    assert (verdict(within, 1.0, 0.1), verdict(within, 20.0, 0.1)) == ("holds", "does not hold")
    assert verdict(about, None, 0.1) == "not settled"


def test_settling_within_a_band():
    time = np.arange(0, 5, 0.01)
    e = np.where(time < 1.0, 1.0, 0.001)
    assert settling_within(time, e, 0.0, 0.01) == pytest.approx(1.0)
    assert settling_within(time, e, 0.0, 1e-4) is None


@pytest.mark.parametrize("fault", ["nan_ranges", "stuck_gyro", "infinite_accel"])
def test_bad_sensor_input_never_reaches_the_torques(fault, host_build):
    """A second of the experiment's closed loop with every UWB range NaN, the gyro stuck at its first
    reading, or the accelerometer infinite from t = 0.2 s: the estimate and the torques stay finite."""
    from twip.experiment.experiment_runs import experiment_run
    settings = load_experiment()
    backend = CBackend(settings.model, host_build)
    run = experiment_run(settings, backend, "kalman", seed=5, duration=1.0)
    stuck = {}

    def broken(readings):
        if readings.t < 0.2:
            stuck.setdefault("gyro", readings.gyro.copy())
            return readings
        if fault == "nan_ranges":
            return dataclasses.replace(readings, ranges=np.full(4, np.nan), uwb_new=True)
        if fault == "stuck_gyro":
            return dataclasses.replace(readings, gyro=stuck["gyro"])
        return dataclasses.replace(readings, accel=np.full(3, np.inf))

    run.observer.fault = broken
    log = simulate(run, backend)
    assert np.all(np.isfinite(log.estimate)) and np.all(np.isfinite(log.torques))
    assert log.failure is None or "non-finite" not in log.failure


def test_the_report_compares_the_uwb_methods(pipeline):
    """Section 'UWB position': the three methods, without and with outliers, least squares the best."""
    report = (pipeline / "report.md").read_text()
    section = report.split("## UWB position: the three methods on the same ranges")[1].split("\n## ")[0]
    rows = {tuple(cell.strip() for cell in line.split("|")[1:3]): float(line.split("|")[3])
            for line in section.splitlines() if line.startswith("| ") and "method" not in line}
    assert len(rows) == 6
    for outliers in ("without", "with"):
        assert rows[("Gauss-Newton, four ranges", outliers)] < rows[("(42) as printed", outliers)]


# --- the smoothed set, latency, the recorded fixes -----------------------------------------------------

class _Fixed:
    """An inner observer whose estimate is `x_hat` whatever it is fed."""

    def __init__(self, x_hat):
        self.x_hat, self.log, self.fault = np.asarray(x_hat, dtype=float), None, None

    def reset(self, x0):
        pass

    def estimate(self, t, x, xdot):
        return self.x_hat.copy()


def test_the_smoothed_position_blends_dead_reckoning_and_fixes():
    """Standing still (v = 0) with the fix 1 m off the start: the position approaches it as
    (1 - 2 pi f_c dt)^n, the first-order blend of the module docstring (exact to rounding, 1e-12);
    moving at v = 0.5 m/s along delta = 0 with the fix following the truth, it stays on the truth."""
    from twip.experiment.estimator_sets import POSITION_CROSSOVER_HZ, SmoothedPosition

    dt, fix = 1e-3, np.zeros(8)
    fix[0] = 1.0
    smoothed = SmoothedPosition(_Fixed(fix), dt)
    smoothed.reset(np.zeros(8))
    for _ in range(3000):
        x_hat = smoothed.estimate(0.0, np.zeros(8), np.zeros(8))
    assert x_hat[0] == pytest.approx(1 - (1 - 2 * math.pi * POSITION_CROSSOVER_HZ * dt) ** 3000, abs=1e-12)
    assert x_hat[1] == 0.0 and smoothed.log is None and smoothed.fault is None

    class Moving(_Fixed):
        def estimate(self, t, x, xdot):
            out = np.zeros(8)
            out[0], out[5] = 0.5 * t, 0.5
            return out

    moving = SmoothedPosition(Moving(np.zeros(8)), dt)
    moving.reset(np.zeros(8))
    for n in range(2000):
        x_hat = moving.estimate(n * dt, np.zeros(8), np.zeros(8))
    assert x_hat[0] == pytest.approx(0.5 * 1999 * dt, abs=1e-12)   # the dead reckoning matches the fix


def test_a_computation_delay_feeds_the_estimate_of_periods_ago(host_build):
    """The true state with the torques one period late: the controller sees the initial state first,
    then at each period the state of the period before (exact)."""
    from twip.experiment.experiment_runs import experiment_run

    settings = load_experiment()
    backend = CBackend(settings.model, host_build)
    run = experiment_run(settings, backend, "true", seed=0, duration=0.05, latency=(0.0, 0.0, 1))
    log = simulate(dataclasses.replace(run, log_period=run.dt), backend)
    assert np.array_equal(log.estimate[0], log.state[0])
    assert np.array_equal(log.estimate[1:], log.state[:-1])
    plain = experiment_run(settings, backend, "true", seed=0, duration=0.05)
    assert plain.observer is None   # the true state without latency: the run in one C call


def test_delayed_readings_hand_on_the_measurement_of_periods_ago():
    """UWB two periods and IMU one period late: each reading's ranges are those of two calls before
    (none before there were any), its gyro the one of the call before, its counts its own."""
    from twip.experiment.estimator_sets import DelayedReadings
    from twip.simulation.sensing.sensor_models import SensorReadings

    delay = DelayedReadings(uwb=2, imu=1)
    outs = [delay(SensorReadings(float(n), np.full(4, float(n)), True, np.full(3, float(n)), np.zeros(3), True,
                                 np.array([n, n]))) for n in range(5)]
    assert np.all(np.isnan(outs[0].ranges)) and not outs[1].uwb_new
    assert [o.ranges[0] for o in outs[2:]] == [0.0, 1.0, 2.0]
    assert [o.gyro[0] for o in outs] == [0.0, 0.0, 1.0, 2.0, 3.0]
    assert [o.counts[0] for o in outs] == [0, 1, 2, 3, 4]


def test_recorded_fixes_are_the_closed_form_of_the_ranges():
    """Noise-free ranges of a tag standing at (1, 2), upright and heading along x: every recorded fix is
    (1, 2) to the closed form's rounding (1e-9), and its figures against a reference at (1.1, 2) are a
    10 cm error in x, none in y."""
    from twip.experiment.metrics import recorded_figures, recorded_fixes
    from twip.params import load_params
    from twip.params.sensors import load_sensors
    from twip.simulation.sensing.observers import ObserverLog
    from twip.simulation.sensing.sensor_models import SensorReadings, UwbRanging

    sensors, params = load_sensors(), load_params()
    x = np.zeros(8)
    x[0], x[1] = 1.0, 2.0
    ranges = UwbRanging(sensors.uwb, params.values["r"], np.random.default_rng(0)).true_ranges(x)

    class Observer:
        log = ObserverLog()

    for n in range(30):
        got = ranges if n % 10 == 0 else np.full(4, np.nan)
        Observer.log.append(n * 0.01, x, x, SensorReadings(n * 0.01, got, n % 10 == 0, np.zeros(3), np.zeros(3), True))
    fixes = recorded_fixes(Observer(), sensors, params)
    assert fixes.shape == (3, 3) and np.allclose(fixes[:, 1:], [1.0, 2.0], rtol=0, atol=1e-9)
    figures = recorded_figures(fixes, lambda t: np.array([1.1, 2.0, 0, 0, 0, 0, 0]))
    assert figures["rms_e_x"] == pytest.approx(0.1, abs=1e-9) and figures["rms_e_y"] == pytest.approx(0.0, abs=1e-9)
    assert figures["within_pct"] == 100.0


def test_torque_chatter_is_the_fast_part_of_the_torque():
    """A slow ramp plus a +-0.01 N m period-to-period square wave: the chatter is the square wave less
    its 21-sample average, 0.01 (1 - 1/21) N m; the ramp alone has none (exact to rounding: 1e-9)."""
    from twip.experiment.metrics import torque_chatter
    from twip.simulation.loop.closed_loop import RunLog

    time = np.arange(0, 2, 1e-3)
    square = 0.01 * np.where(np.arange(len(time)) % 2 == 0, 1.0, -1.0)
    ramp = 0.1 * time

    def log(torque):
        return RunLog(time, np.zeros((len(time), 8)), np.zeros((len(time), 7)), np.stack([torque, torque], 1),
                      np.zeros((len(time), 1)), np.zeros((len(time), 1)))

    assert torque_chatter(log(ramp + square)) == pytest.approx(0.01 * (1 - 1 / 21), abs=1e-9)
    assert torque_chatter(log(ramp)) == pytest.approx(0.0, abs=1e-9)


def test_r_hat_grows_without_any_noise(host_build):
    """2S-B on the true state (no sensors, the run in one C call): r_hat2 of (27) as printed still grows
    (the discrete sliding keeps |sigma| ~ dt r_hat away from zero), and the leakage remedy bounds it."""
    from twip.experiment.experiment_runs import Job, run_job
    from twip.simulation.batch import make_backend

    settings = load_experiment()
    backend = make_backend("c", settings.model, host_build)
    settings = dataclasses.replace(settings, adaptation_duration=3.0)
    grown = run_job(settings, backend, Job("adaptation", "true", 0, remedy="none"))
    r_hat2 = grown.log.column("r_hat2")
    assert grown.log.estimate is None and r_hat2[-1] > r_hat2[len(r_hat2) // 2] > 0
    leaked = run_job(settings, backend, Job("adaptation", "true", 0, remedy="leakage"))
    assert leaked.log.column("r_hat2")[-1] < r_hat2[-1]


def test_what_the_paper_sets_fall_depends_on():
    """The hold when noise-free fixes fall at the paper's rate on every seed and on none at 100 Hz (the
    experiment's runs); the noise when noise-free fixes stay up; neither alone otherwise."""
    from twip.experiment.experiment_report import NOISE_FREE, NOISE_FREE_FAST, fall_depends_on

    hold = fall_depends_on({"paper": [True] * 3, NOISE_FREE: [True] * 3, NOISE_FREE_FAST: [False] * 3}, 0.05)
    assert hold.startswith("The fall does not need the fixes' noise") and "up to 5 cm" in hold
    noise = fall_depends_on({"paper": [True] * 3, NOISE_FREE: [False] * 3, NOISE_FREE_FAST: [False] * 3}, 0.05)
    assert noise.startswith("The fall depends on the fixes' noise")
    mixed = fall_depends_on({NOISE_FREE: [True, False, True], NOISE_FREE_FAST: [False] * 3}, 0.05)
    assert mixed.startswith("Neither") and "2 of 3" in mixed
    # noise-free fixes that also fall at 100 Hz: not the hold
    assert fall_depends_on({NOISE_FREE: [True] * 3, NOISE_FREE_FAST: [True] * 3}, 0.05).startswith("Neither")


def test_a_latency_is_whole_control_periods_and_needs_sensors():
    """2 ms at 1 kHz is two periods; 1.5 ms is refused, naming the period; a sensor latency on the true
    state (no sensors to delay) is refused; no latency leaves the observer as it was."""
    from twip.experiment.estimator_sets import DelayedEstimate, periods_of, with_latency

    assert periods_of(2e-3, 1e-3) == 2 and periods_of(0.0, 1e-3) == 0
    with pytest.raises(ValueError, match="whole number of control periods of 0.001 s"):
        periods_of(1.5e-3, 1e-3)
    with pytest.raises(ValueError, match="needs an estimator set with sensors"):
        with_latency(TrueState(), 1e-3, uwb=0.1)
    plain = TrueState()
    assert with_latency(plain, 1e-3) is plain
    assert isinstance(with_latency(plain, 1e-3, computation=1), DelayedEstimate)


def test_the_report_says_whether_r_hat_grew_without_noise():
    """The sentence reads the `none` remedy's r_hat1 and r_hat2: grown when both end above their value
    at half the run, else not on every loop."""
    from twip.experiment.experiment_report import _noiseless_growth
    from twip.experiment.experiment_runs import AdaptationRun
    from twip.simulation.loop.closed_loop import RunLog

    def run(r_hat2_grows):
        time = np.arange(0.0, 1.0, 0.01)
        c = np.zeros((len(time), 2))
        c[:, 0] = time                                 # r_hat1 grows
        c[:, 1] = time if r_hat2_grows else np.minimum(time, 0.3)
        log = RunLog(time, np.zeros((len(time), 8)), np.zeros((len(time), 7)), np.zeros((len(time), 2)),
                     np.zeros((len(time), 1)), c, {"controller_state": ("r_hat1", "r_hat2")})
        return AdaptationRun("none", 0, log, 0.0, estimator="true")

    assert _noiseless_growth([run(True)]).startswith("As printed r_hat grows with no noise at all")
    stopped = _noiseless_growth([run(False)])
    assert stopped.startswith("As printed r_hat does not grow on every loop") and "off zero" not in stopped


def test_what_the_smoothed_sets_fall_depends_on():
    """Nothing when it stays up; the fixes' errors when it falls as configured and stays up on every seed
    without any UWB error; not only those when it falls without them too."""
    from twip.experiment.experiment_report import SMOOTHED_CLEAN, smoothed_fall_depends_on

    assert smoothed_fall_depends_on({"paper_smoothed": [False] * 3, SMOOTHED_CLEAN: [False] * 3}) == ""
    errors = smoothed_fall_depends_on({"paper_smoothed": [False, True, False], SMOOTHED_CLEAN: [False] * 3})
    assert errors.startswith("`paper_smoothed` falls on 1 of 3 seeds: without any UWB error it stays up")
    other = smoothed_fall_depends_on({"paper_smoothed": [False, True, False], SMOOTHED_CLEAN: [False, True, False]})
    assert "not only through the fixes' errors" in other


def test_the_estimate_errors_leave_out_the_fall():
    """A tilt estimate 2 deg off until 0.85 s and 30 deg off after, in a run that falls at 1 s: the peak
    before the fall is 2 deg (the last `BEFORE_FALL` = 0.2 s left out); the same run staying up: 30 deg.
    The position error is a constant 3-4-5 triangle: 0.05 m (exact to rounding, 1e-12)."""
    from twip.experiment.experiment_report import errors_before_fall
    from twip.simulation.loop.closed_loop import RunLog

    time = np.arange(0.0, 1.0, 0.01)
    state = np.zeros((len(time), 8))
    estimate = state.copy()
    estimate[:, 0], estimate[:, 1] = 0.03, 0.04
    estimate[:, 6] = np.radians(np.where(time < 0.85, 2.0, 30.0))

    def log(failed_at):
        return RunLog(time, state, np.zeros((len(time), 7)), np.zeros((len(time), 2)), np.zeros((len(time), 1)),
                      np.zeros((len(time), 1)), failed_at=failed_at,
                      failure=None if failed_at is None else "fall: |theta| > 41.8 deg", estimate=estimate)

    tilt, position = errors_before_fall(log(1.0))
    assert tilt == pytest.approx(2.0, abs=1e-12) and position == pytest.approx(0.05, abs=1e-12)
    assert errors_before_fall(log(None))[0] == pytest.approx(30.0, abs=1e-12)


def test_fig15_draws_the_recorded_speeds_beside_the_true_ones():
    """Fig. 15 (b), (c), (d) and (f) of a run with an estimate: beside the truth, the estimate the
    vehicle records (what the paper's measured curves are), against the law's v_d and omega_d; a run on
    the true state draws no estimate. The estimate is offset, so its curve is not the truth's."""
    from twip.experiment.figures import _draw
    from twip.figures import subplots
    from twip.params.names import ControllerState, Diagnostic, State
    from twip.simulation.loop.closed_loop import LOG_NAMES, RunLog, estimate_names

    time = np.arange(0.0, 1.0, 0.01)
    state = np.zeros((len(time), len(State)))
    state[:, State.v] = state[:, State.omega] = 0.5
    estimate = state + 0.01
    diagnostics = np.zeros((len(time), len(Diagnostic)))
    diagnostics[:, Diagnostic.v_d] = diagnostics[:, Diagnostic.omega_d] = 0.5
    log = RunLog(time, state, np.zeros((len(time), 7)), np.zeros((len(time), 2)), diagnostics,
                 np.zeros((len(time), len(ControllerState))), estimate=estimate,
                 names=LOG_NAMES | {"estimate": estimate_names(State.names())})
    expected = {"b": ["v", "v_hat", "v_d"], "c": ["omega", "omega_hat", "omega_d"],
                "d": ["omega - omega_d", "with the estimate"], "f": ["delta_r - delta", "with the estimate"]}
    _, axes = subplots(2, len(expected))
    for (letter, labels), with_estimate, without in zip(expected.items(), axes[0], axes[1]):
        _draw(with_estimate, letter, log, True)
        _draw(without, letter, log, False)
        assert [line.get_label() for line in with_estimate.lines] == labels
        assert [line.get_label() for line in without.lines] == [label for label in labels
                                                                 if "hat" not in label and "estimate" not in label]
    recorded = axes[0][2].lines[1].get_ydata()
    np.testing.assert_allclose(recorded, 0.01, atol=1e-12)   # omega_hat - omega_d, not omega - omega_d

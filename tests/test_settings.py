"""Controller-gain and scenario files: shipped contents, and one clear line for bad input."""

from __future__ import annotations

import math
import re

import pytest

from tests.support import run_cli
from twip.derivation.control_symbols import GAIN_NAMES
from twip.params import DEFAULT_PARAMS_PATH, ParamsError, load_params
from twip.params.control import DEFAULT_CONTROL_PATH, GAIN_SOURCES, SLIDING_KEYS, GainSource, load_control
from twip.params.scenarios import (
    DEFAULT_SCENARIOS_PATH,
    FailureSettings,
    LimitSettings,
    largest_corner_radius,
    load_scenarios,
)
from twip.simulation.scenarios.trajectories import hexagon_lap_length


def test_shipped_control_file_holds_the_paper_s_tables():
    control = load_control()
    assert control.dt == pytest.approx(1e-3)
    assert control.gains["sliding"] == {"c_1": 5.0, "c_2": 0.4, "c_3": 4.0, "alpha": 4.0, "k_1": 5.0, "k_2": 12.0,
                                        "k_3": 10.0, "k_4": 15.0, "gamma_1": 0.125, "gamma_2": pytest.approx(1 / 3)}
    assert control.gains["backstepping"] == {"lambda_1": 1.0, "lambda_2": 1.0, "lambda_3": 20.0, "lambda_4": 5.0}
    assert control.gains["pid"]["kp_theta"] == 3.0 and control.gains["pid"]["kd_v"] == 1.5


def test_shipped_scenarios():
    scenarios = load_scenarios()
    assert set(scenarios.trajectories) == {"circle", "trifolium", "hexagon"}
    assert scenarios.trajectories["trifolium"].duration == pytest.approx(3.141592653589793 / 0.05)
    hexagon = scenarios.trajectories["hexagon"]
    # one lap of the rounded path; the file's value is the formula's to its printed 16 digits
    assert hexagon.duration == pytest.approx(hexagon_lap_length(4.0, 0.5) / 0.5, rel=1e-15)
    assert hexagon.shape == {"circumradius": 4.0, "v_r": 0.5, "corner_radius": 0.5}
    assert set(scenarios.cases) == {f"case{i}" for i in range(1, 7)}


def _edited(tmp_path, source, old, new):
    path = tmp_path / source.name
    text = source.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, expected", [
    ('kind = "hexagon"', 'kind = "octagon"',
     "key 'trajectory.hexagon.kind': expected one of circle, trifolium, hexagon"),
    ("radius = 1.0", 'radius = "one"', "key 'trajectory.circle.radius': expected a number in (0, 10000] m (up to a 10 "
     "km test track), got str"),
    ("substeps = 1 ", "substeps = 0 ", "key 'simulation.substeps': expected an integer in [1, 1000] (1 ms RK4 steps at "
     "a 1 Hz control rate), got 0"),
    ("duration = 30.0", "duration = -30.0", "key 'trajectory.circle.duration': expected a number in (0, 86400] s (up "
     "to a day)"),
    ("log_period = 0.01", "log_period = nan", "key 'simulation.log_period': expected a number in [1e-5, 86400] s (the "
     "fastest control period to a day)"),
    ("start = [1.3, -0.3, 2.0943951023931953]", "start = [1.3, -0.3]",
     "key 'trajectory.circle.start': expected [x, y, delta]"),
])
def test_bad_scenario_entries(tmp_path, old, new, expected):
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, old, new)
    with pytest.raises(ParamsError) as caught:
        load_scenarios(path)
    assert str(caught.value).startswith(f"{path}: ") and expected in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("old, new, expected", [
    ('rasmc_form = "model_based"', 'rasmc_form = "adaptive"',
     "key 'controller.rasmc_form': expected one of printed, printed_signed, model_based"),
    ("gamma_1 = 0.125", "gamma_1 = 0.0", "key 'sliding.gamma_1': expected a number in (0, 1e6] (a 1 um error to 1 N "
     "m), got 0.0"),
    ("k_x = 1.0", "k_x = -1.0", "key 'dmlf.k_x': expected a number in [0, 1e6] (a 1 um error to 1 N m)"),
    ("lambda_4 = 5.0\n", "", "key 'backstepping.lambda_4': missing"),
])
def test_bad_control_entries(tmp_path, old, new, expected):
    path = _edited(tmp_path, DEFAULT_CONTROL_PATH, old, new)
    with pytest.raises(ParamsError) as caught:
        load_control(path)
    assert str(caught.value).startswith(f"{path}: ") and expected in str(caught.value)


def test_paper_command_exits_2_on_a_bad_scenario_and_writes_nothing(tmp_path):
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, 'kind = "circle"', 'kind = "ellipse"')
    out = tmp_path / "paper"
    result = run_cli("paper", "--scenarios", str(path), "--out", str(out))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "trajectory.circle.kind" in result.stderr
    assert not out.exists()


def _line_replaced(tmp_path, source, start, new):
    """A copy of `source` whose one line starting with `start` is `new`."""
    lines = source.read_text().splitlines(keepends=True)
    (index,) = [i for i, line in enumerate(lines) if line.startswith(start)]
    lines[index] = new + "\n"
    path = tmp_path / source.name
    path.write_text("".join(lines))
    return path


def _raises_one_line(load, path) -> str:
    with pytest.raises(ParamsError) as caught:
        load(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: key '") and len(message.splitlines()) == 1
    return message


def test_cases_that_is_not_a_table_is_named(tmp_path):
    text = DEFAULT_SCENARIOS_PATH.read_text()
    path = tmp_path / "scenarios.toml"
    path.write_text(text[:text.index("[inner_study.cases]")] + "cases = 5\n")
    message = _raises_one_line(load_scenarios, path)
    assert "key 'inner_study.cases': expected tables inner_study.cases.<case>, got int 5" in message


def test_missing_shape_key_is_named_by_its_full_dotted_key(tmp_path):
    message = _raises_one_line(load_scenarios, _edited(tmp_path, DEFAULT_SCENARIOS_PATH, "radius = 1.0\n", ""))
    assert message == (f"{tmp_path / 'scenarios.toml'}: key 'trajectory.circle.radius': missing; expected a number "
                       "in (0, 10000] m (up to a 10 km test track)")


def test_a_case_that_is_not_a_table_says_a_table_was_expected(tmp_path):
    path = _line_replaced(tmp_path, DEFAULT_SCENARIOS_PATH, "case3 = ", "case3 = 5")
    message = _raises_one_line(load_scenarios, path)
    assert "key 'inner_study.cases.case3': expected a table with c_1, c_2" in message and message.endswith("got int 5")


def test_controller_settings_do_not_depend_on_the_gain_section_loop(tmp_path, monkeypatch):
    """[controller] is read on its own, so a schema whose loop lacks it cannot leave rate or form unset."""
    from twip.params import control as settings
    without = {name: keys for name, keys in settings._CONTROL_SECTIONS.items() if name != "controller"}
    monkeypatch.setattr(settings, "_CONTROL_SECTIONS", without)
    text = DEFAULT_CONTROL_PATH.read_text()
    path = tmp_path / "control.toml"
    path.write_text(text[text.index("[sliding]"):])
    message = _raises_one_line(load_control, path)
    assert "key 'controller': missing; expected a table with rate_hz, rasmc_form" in message


@pytest.mark.parametrize("old, new, expected", [
    ("[trajectory.circle]", "[trajectory]\nline = 5\n[trajectory.circle]",
     "key 'trajectory.line': expected a table with kind, the kind's shape keys, start, duration, got int 5"),
    ("start = [1.3, -0.3, 2.0943951023931953]", 'start = [1.3, "a", 2.0]',
     "key 'trajectory.circle.start': expected [x, y, delta] of finite numbers, x and y in [-1e6, 1e6] m (within 1000 "
      "km), delta in [-1000, 1000] rad (within 160 turns), got list [1.3, 'a', 2.0]"),
    ("start = [1.3, -0.3, 2.0943951023931953]", "start = [1.3, nan, 2.0]",
     "key 'trajectory.circle.start': expected [x, y, delta] of finite numbers"),
    ("start = [1.3, -0.3, 2.0943951023931953]", "start = 1.3",
     "key 'trajectory.circle.start': expected [x, y, delta] of finite numbers, x and y in [-1e6, 1e6] m (within 1000 "
      "km), delta in [-1000, 1000] rad (within 160 turns), got float 1.3"),
    ('kind = "circle"', "kind = 3",
     "key 'trajectory.circle.kind': expected one of circle, trifolium, hexagon, got int 3"),
    ("substeps = 1 ", "substeps = 1.0 ", "key 'simulation.substeps': expected an integer in [1, 1000] (1 ms RK4 steps "
     "at a 1 Hz control rate), got float 1.0"),
    ("substeps = 1 ", "substeps = true ", "key 'simulation.substeps': expected an integer in [1, 1000] (1 ms RK4 steps "
     "at a 1 Hz control rate), got bool True"),
    ("v_d = 0.5", "v_d = [0.5]", "key 'inner_study.v_d': expected a number in [-100, 100] m/s (up to 360 km/h), got "
     "list [0.5]"),
    ("[inner_study]", '[inner_study]\n"odd\\nkey" = 1', "key 'inner_study.\"odd\\nkey\"': unknown; expected only v_d"),
    ("[trajectory.circle]", "[extra]\n[trajectory.circle]", "key 'extra': unknown section; expected only simulation"),
])
def test_every_bad_scenario_value_is_one_line_naming_its_key(tmp_path, old, new, expected):
    message = _raises_one_line(load_scenarios, _edited(tmp_path, DEFAULT_SCENARIOS_PATH, old, new))
    assert expected in message


@pytest.mark.parametrize("old, new, expected", [
    ("rate_hz = 1000.0", "rate_hz = 1" + "0" * 400, "key 'controller.rate_hz': expected a number in [1, 100000] Hz (a "
     "1 Hz loop to a 100 kHz one), got 1000"),
    ('rasmc_form = "model_based"', "rasmc_form = 1",
     "key 'controller.rasmc_form': expected one of printed, printed_signed, model_based, got int 1"),
    ("[smc]", "[smc]\nk_1 = 1.0", "key 'smc.k_1': unknown; expected only eps_1, eta_1, eps_2, eta_2"),
])
def test_every_bad_control_value_is_one_line_naming_its_key(tmp_path, old, new, expected):
    assert expected in _raises_one_line(load_control, _edited(tmp_path, DEFAULT_CONTROL_PATH, old, new))


def test_a_section_that_is_not_a_table_is_named(tmp_path):
    text = DEFAULT_CONTROL_PATH.read_text()
    path = tmp_path / "control.toml"
    path.write_text("sliding = 4\n" + text[:text.index("[sliding]")] + text[text.index("[smc]"):])
    assert "key 'sliding': expected a table with c_1, c_2" in _raises_one_line(load_control, path)


def _slot(k, name):
    return k[GAIN_NAMES.index(name)]


def test_every_slot_of_the_generated_gain_vector_has_a_source():
    assert set(GAIN_NAMES) <= set(GAIN_SOURCES)
    k = load_control().vector(GAIN_NAMES)
    assert k.shape == (len(GAIN_NAMES),) and k.dtype == float


def test_gain_vector_slots_by_value():
    k = load_control().vector(GAIN_NAMES)
    assert _slot(k, "dt") == pytest.approx(1e-3)                 # 1 / controller.rate_hz
    assert _slot(k, "alpha_s") == 4.0                            # sliding.alpha
    assert _slot(k, "rasmc_model_based") == 1.0                  # controller.rasmc_form = "model_based"
    assert _slot(k, "gamma_2") == pytest.approx(1 / 3)
    assert [_slot(k, name) for name in ("eta_2", "kd_theta", "lambda_3", "k_delta")] == [10.0, 0.5, 20.0, 4.0]


def test_gain_vector_follows_the_order_asked_for():
    assert list(load_control().vector(("k_x", "dt", "c_2"))) == [1.0, pytest.approx(1e-3), 0.4]


def test_printed_form_clears_the_model_based_slot():
    control = load_control()
    printed = control.with_form("printed")
    assert printed.rasmc_form == "printed" and control.rasmc_form == "model_based"
    assert list(printed.vector(("rasmc_model_based",))) == [0.0]
    with pytest.raises(ValueError, match="rasmc_form 'adaptive': expected one of printed, printed_signed, "
                                         "model_based"):
        control.with_form("adaptive")


def test_a_case_of_table_2_replaces_the_sliding_section():
    control = load_control()
    case5 = load_scenarios().cases["case5"]
    k = control.vector(GAIN_NAMES, sliding=case5)
    assert (_slot(k, "c_1"), _slot(k, "alpha_s"), _slot(k, "k_3"), _slot(k, "gamma_1")) == (0.5, 3.0, 3.0, 3.0)
    assert _slot(k, "eta_1") == 5.0 and _slot(k, "dt") == pytest.approx(1e-3)   # other sections unchanged
    with pytest.raises(ValueError, match="sliding: expected the keys c_1, c_2"):
        control.vector(GAIN_NAMES, sliding={key: 1.0 for key in SLIDING_KEYS[1:]})


@pytest.mark.parametrize("name", ["nonsense", "alpha", "rate_hz", "rasmc_form"])
def test_a_slot_without_a_source_is_named(name):
    """A file key renamed by an alias (alpha, rate_hz, rasmc_form) has no slot of its own name."""
    with pytest.raises(ValueError, match=f"gain slot '{name}': no source"):
        load_control().vector(("dt", name))


def test_two_sections_with_one_key_need_an_alias():
    from twip.params.control import _gain_sources
    sections = {"smc": ("eta_1", "k_1"), "sliding": ("k_1",)}
    with pytest.raises(ValueError, match=r"gain slot 'k_1': a key of both \[smc\] and \[sliding\]"):
        _gain_sources(sections, {})
    sources = _gain_sources(sections, {"k_1_smc": GainSource("smc", "k_1")})
    assert sources["k_1"].section == "sliding" and sources["k_1_smc"] == GainSource("smc", "k_1")


@pytest.mark.parametrize("line, expected", [
    ('"odd\\nkey" = 1', "key '\"odd\\nkey\"': unknown parameter"),
    ("m = 1" + "0" * 400, "key 'm': expected a positive finite number in [0.001, 1000] kg (a toy to a car), got 1000"),
])
def test_the_parameter_file_gives_one_line_too(tmp_path, line, expected):
    path = tmp_path / "twip.toml"
    path.write_text(DEFAULT_PARAMS_PATH.read_text().replace("m = 2.0", line, 1))
    assert expected in _raises_one_line(load_params, path)


@pytest.mark.parametrize("load, source", [(load_params, DEFAULT_PARAMS_PATH), (load_scenarios, DEFAULT_SCENARIOS_PATH)])
def test_an_integer_of_too_many_digits_is_not_valid_toml(tmp_path, load, source):
    path = tmp_path / source.name
    path.write_text(f"too_long = 1{'0' * 5000}\n" + source.read_text())
    with pytest.raises(ParamsError, match=r"not valid TOML: Exceeds the limit") as caught:
        load(path)
    assert str(caught.value).startswith(f"{path}: ") and "\n" not in str(caught.value)


# --- the limits of a real vehicle: [controller] reference_rates, [actuator], [failure], [limits], [plant] ---

def test_shipped_actuator_and_rates():
    control = load_control()
    assert (control.rasmc_form, control.pid_form, control.reference_rates) == \
        ("model_based", "filtered", "analytic")
    assert (control.torque_limit, control.torque_bound, control.anti_windup) == (0.834, 0.834, "conditional")
    assert (control.stall_torque, control.no_load_speed, control.v_d_limit) == (0.834, 55.5, 1.1)


def test_the_laws_motor_is_the_plants():
    """control.toml's motor line (what the laws saturate to) is the motor scenarios.toml simulates,
    and its stall torque the drive's limit: the shipped controller knows its vehicle's motor."""
    control, motor = load_control(), load_scenarios().dc_motor
    assert (control.stall_torque, control.no_load_speed) == (motor.stall_torque, motor.no_load_speed)
    assert control.torque_limit == motor.stall_torque
    k = dict(zip(GAIN_NAMES, control.vector()))
    # the slope of the line, stall / no-load (rel 1e-15: one float division)
    assert k["motor_damping"] == pytest.approx(0.834 / 55.5, rel=1e-15)
    assert (k["motor_stall_torque"], k["v_d_limit"]) == (0.834, 1.1)
    assert dict(zip(GAIN_NAMES, control.with_actuator(stall_torque=0.0, v_d_limit=0.0).vector())).items() >= {
        "motor_stall_torque": math.inf, "motor_damping": 0.0, "v_d_limit": math.inf}.items()


def test_a_motor_line_without_a_no_load_speed_is_one_line(tmp_path):
    path = _edited(tmp_path, DEFAULT_CONTROL_PATH, "no_load_speed = 55.5", "no_load_speed = 0")
    message = _raises_one_line(load_control, path)
    assert "key 'actuator.no_load_speed': expected a number > 0 with stall_torque 0.834" in message


def test_shipped_failure_limits_and_plant():
    scenarios = load_scenarios()
    assert scenarios.failure == FailureSettings(bumper_height=0.04, bumper_offset=0.06, speed_limit=3.0,
                                                saturation_time=1.0)
    assert scenarios.limits == LimitSettings(friction_coefficient=0.8, wheel_speed_limit=55.5)
    assert scenarios.motor == "dc"
    motor = scenarios.dc_motor
    assert (motor.supply_voltage, motor.stall_torque, motor.stall_current, motor.no_load_speed) == \
        (12.0, 0.834, 5.5, 55.5)
    # the datasheet's 530 rpm, rounded to the file's 3 digits
    assert motor.no_load_speed == pytest.approx(530 * 2 * math.pi / 60, abs=5e-2)
    # derived constants, exact ratios of the file's values (rel 1e-15: float division only)
    assert motor.resistance == pytest.approx(12.0 / 5.5, rel=1e-15)
    assert motor.torque_constant == pytest.approx(0.834 / 5.5, rel=1e-15)
    assert motor.back_emf_constant == pytest.approx(12.0 / 55.5, rel=1e-15)


def test_new_gain_slots_by_value():
    control = load_control()
    k = control.vector(GAIN_SOURCES_NEW)
    assert dict(zip(GAIN_SOURCES_NEW, k)) == {"rasmc_signed": 0.0, "rasmc_model_based": 1.0, "rates_analytic": 1.0,
                                              "torque_limit": 0.834, "anti_windup": 1.0}
    signed = control.with_form("printed_signed").with_reference_rates("difference")
    assert list(signed.vector(GAIN_SOURCES_NEW[:3])) == [1.0, 0.0, 0.0]
    assert list(control.with_form("printed").vector(("rasmc_signed", "rasmc_model_based"))) == [0.0, 0.0]
    unlimited = control.with_actuator(torque_limit=0, anti_windup="none")
    assert (unlimited.torque_limit, unlimited.torque_bound) == (0.0, math.inf)
    assert list(unlimited.vector(("torque_limit", "anti_windup"))) == [math.inf, 0.0]
    assert control.with_actuator(anti_windup="none").torque_limit == 0.834   # None keeps the other
    assert control.with_actuator(torque_limit=2).anti_windup == "conditional"


def test_adaptation_remedy_fills_only_its_own_slot():
    """The shipped file keeps the paper's r_hat (27); a remedy puts its value in its slot and 0 in the other's."""
    control = load_control()
    slots = ("r_hat_dead_zone", "r_hat_leakage")
    assert (control.adaptation, control.dead_zone, control.leakage) == ("none", 0.05, 0.05)
    assert list(control.vector(slots)) == [0.0, 0.0]
    assert list(control.with_adaptation("dead_zone").vector(slots)) == [0.05, 0.0]
    assert list(control.with_adaptation("leakage", leakage=0.2).vector(slots)) == [0.0, 0.2]
    with pytest.raises(ValueError, match=re.escape("adaptation remedy 'sigma': expected one of none, dead_zone")):
        control.with_adaptation("sigma")
    with pytest.raises(ValueError, match=re.escape("leakage -1: expected a finite number >= 0")):
        control.with_adaptation("leakage", leakage=-1)


GAIN_SOURCES_NEW = ("rasmc_signed", "rasmc_model_based", "rates_analytic", "torque_limit", "anti_windup")


@pytest.mark.parametrize("call, expected", [
    (lambda c: c.with_reference_rates("numeric"), "reference_rates 'numeric': expected one of analytic, difference"),
    (lambda c: c.with_actuator(torque_limit=-1.0), "torque_limit -1.0: expected a finite number >= 0"),
    (lambda c: c.with_actuator(torque_limit=math.inf), "torque_limit inf: expected a finite number >= 0"),
    (lambda c: c.with_actuator(torque_limit=math.nan), "torque_limit nan: expected a finite number >= 0"),
    (lambda c: c.with_actuator(torque_limit="1.0"), "torque_limit '1.0': expected a finite number >= 0"),
    (lambda c: c.with_actuator(torque_limit=True), "torque_limit True: expected a finite number >= 0"),
    (lambda c: c.with_actuator(anti_windup="back_calculation"),
     "anti_windup 'back_calculation': expected one of conditional, none"),
    (lambda c: c.with_pid_form("ideal"), "pid_form 'ideal': expected one of error_difference"),
])
def test_copy_helpers_refuse_what_the_file_would(call, expected):
    with pytest.raises(ValueError, match=re.escape(expected)):
        call(load_control())


@pytest.mark.parametrize("old, new, expected", [
    ('reference_rates = "analytic"', 'reference_rates = "numeric"',
     "key 'controller.reference_rates': expected one of analytic, difference, got 'numeric'"),
    ('reference_rates = "analytic"\n', "",
     "key 'controller.reference_rates': missing; expected one of analytic, difference"),
    ("torque_limit = 0.834", "torque_limit = -0.834",
     "key 'actuator.torque_limit': expected a number in [0, 10000] N m (0 is none; up to a car's wheel torque), got "
      "-0.834"),
    ("torque_limit = 0.834", 'torque_limit = "0.834"', "key 'actuator.torque_limit': expected a number in [0, 10000] "
     "N m (0 is none; up to a car's wheel torque), got str"),
    ("v_d_limit = 1.1", "v_d_limit = 1e9", "key 'actuator.v_d_limit': expected a number in [0, 100] m/s (0 is none; "
     "up to 100 m/s), got 1000000000.0"),
    ('anti_windup = "conditional"', 'anti_windup = "back_calculation"',
     "key 'actuator.anti_windup': expected one of conditional, none, got 'back_calculation'"),
    ("[actuator]", "[actuator]\nrate_limit = 1.0", "key 'actuator.rate_limit': unknown; expected only torque_limit"),
    ("[actuator]", "[actuator_old]", "key 'actuator_old': unknown section"),
    ('remedy = "none"', 'remedy = "projection"',
     "key 'adaptation.remedy': expected one of none, dead_zone, leakage, got 'projection'"),
    ("leakage = 0.05 ", "leakage = -0.05 ", "key 'adaptation.leakage': expected a number in [0, 1000] 1/s (0 to a 1 ms "
     "time constant), got -0.05"),
    ('rasmc_form = "model_based"', 'rasmc_form = "signed"',
     "key 'controller.rasmc_form': expected one of printed, printed_signed, model_based, got 'signed'"),
])
def test_bad_controller_and_actuator_entries(tmp_path, old, new, expected):
    assert expected in _raises_one_line(load_control, _edited(tmp_path, DEFAULT_CONTROL_PATH, old, new))


def test_a_missing_actuator_section_is_named(tmp_path):
    text = DEFAULT_CONTROL_PATH.read_text()
    path = tmp_path / "control.toml"
    path.write_text(text[:text.index("[actuator]")] + text[text.index("[sliding]"):])
    assert "key 'actuator': missing; expected a table with torque_limit, stall_torque, no_load_speed" in \
        _raises_one_line(load_control, path)


@pytest.mark.parametrize("old, new, expected", [
    ("bumper_height = 0.04", "bumper_height = 0.0",
     "key 'failure.bumper_height': expected a number in (0, 10] m (up to the 10 m mast), got 0.0"),
    ("bumper_offset = 0.06", "bumper_offset = -0.1", "key 'failure.bumper_offset': expected a number in (0, 10] m (up "
     "to the 10 m mast)"),
    ("speed_limit = 3.0", "speed_limit = inf", "key 'failure.speed_limit': expected a number in (0, 100] m/s (up to "
     "360 km/h), got inf"),
    ("saturation_time = 1.0", "saturation_time = -1.0", "key 'failure.saturation_time': expected a number in [0, "
     "86400] s (up to a day)"),
    ("saturation_time = 1.0", 'saturation_time = "1 s"',
     "key 'failure.saturation_time': expected a number in [0, 86400] s (up to a day), got str"),
    ("speed_limit = 3.0 ", "", "key 'failure.speed_limit': missing; expected a number in (0, 100] m/s (up to 360 "
     "km/h)"),
    ("friction_coefficient = 0.8", "friction_coefficient = 0.0",
     "key 'limits.friction_coefficient': expected a number in (0, 10] (rubber on concrete is about 1), got 0.0"),
    ("wheel_speed_limit = 55.5", 'wheel_speed_limit = "fast"',
     "key 'limits.wheel_speed_limit': expected a number in (0, 100000] rad/s (up to a million rpm), got str 'fast'"),
    ('motor = "dc"', 'motor = "stepper"', "key 'plant.motor': expected one of torque, dc, got 'stepper'"),
    ('motor = "dc"', "motor = 1", "key 'plant.motor': expected one of torque, dc, got int 1"),
    ("stall_current = 5.5", "stall_current = 0", "key 'plant.dc_motor.stall_current': expected a number in (0, 10000] "
     "A (a toy motor to a traction drive)"),
    ("no_load_speed = 55.5         # output shaft, at supply_voltage", "no_load_rpm = 530.0  #",
     "key 'plant.dc_motor.no_load_rpm': unknown; expected only"),
    ("[plant.dc_motor]", "[plant.dc]", "key 'plant.dc': unknown; expected only motor, dc_motor"),
    ("[limits]", "[limits]\ntheta_limit = 1.5",
     "key 'limits.theta_limit': unknown; expected only friction_coefficient"),
    ("substeps = 1 ", "torque_limit = 0.0\nsubsteps = 1 ",
     "key 'simulation.torque_limit': unknown; expected only substeps, log_period, initial_theta"),
    ("corner_radius = 0.5", "corner_radius = -0.5",
     "key 'trajectory.hexagon.corner_radius': expected a number in [0, 10000] m (up to a 10 km test track), got -0.5"),
    ("corner_radius = 0.5", "corner_radius = 3.5",
     "key 'trajectory.hexagon.corner_radius': expected a number < circumradius sqrt(3) / 2 = 3.4641 "
     "(the arcs' tangent points must stay on the edges), got 3.5"),
    ("corner_radius = 0.5\n", "", "key 'trajectory.hexagon.corner_radius': missing; expected a number in [0, 10000] m "
     "(up to a 10 km test track)"),
    ("radius = 1.0\n", "radius = 1.0\ncorner_radius = 0.1\n", "key 'trajectory.circle.corner_radius': unknown"),
])
def test_bad_failure_limit_plant_and_hexagon_entries(tmp_path, old, new, expected):
    assert expected in _raises_one_line(load_scenarios, _edited(tmp_path, DEFAULT_SCENARIOS_PATH, old, new))


def test_corner_radius_just_below_the_inradius_is_valid_and_at_it_is_not(tmp_path):
    inradius = largest_corner_radius(4.0)
    below = math.nextafter(inradius, 0.0)
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, "corner_radius = 0.5", f"corner_radius = {below!r}")
    assert load_scenarios(path).trajectories["hexagon"].shape["corner_radius"] == below
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, "corner_radius = 0.5", f"corner_radius = {inradius!r}")
    assert "key 'trajectory.hexagon.corner_radius': expected a number <" in _raises_one_line(load_scenarios, path)
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, "corner_radius = 0.5", "corner_radius = 0")
    assert load_scenarios(path).trajectories["hexagon"].shape["corner_radius"] == 0.0   # the raw hexagon

"""The vehicle's sensors and the estimators' tuning: the ``[sensors]`` tables of ``scenarios.toml``, validated.

``[sensors.uwb]`` is the UWB two-way ranging (four anchors A0-A3 and one tag on the body), ``[sensors.imu]``
the MPU-6050 (3-axis gyroscope and accelerometer on the body), ``[sensors.encoders]`` the wheel encoders,
``[sensors.fusion]`` the estimators' settings (crossover, noise models). The file holds each value in the
unit of its source (deg/s, ug, mg); `load_sensors` converts them to SI once, here.

Each bad entry is a `ParamsError` of one line, ``<file>: key 'sensors.<table>.<key>': <expected>, got
<value>``, built by `SettingsTable` as for every other settings file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from . import ranges
from .settings_table import SettingsTable, as_float, shown_value
from .toml_files import ParamsError, read_toml

#: The shipped scenario file, whose [sensors] tables these are (`twip.params.scenarios` reads the rest,
#: and these with it).
DEFAULT_SCENARIOS_PATH = Path(__file__).with_name("scenarios.toml")

#: Anchors of the UWB system, in the order of the ranges.
ANCHOR_NAMES = ("A0", "A1", "A2", "A3")

_UWB_KEYS = ("anchors", "tag_height", "rate_hz", "range_noise", "outlier_probability", "outlier_bias",
             "dropout_probability")
_IMU_KEYS = ("sample_rate", "mount_height", "gyro_noise_density", "gyro_bias", "gyro_bias_random_walk",
             "accel_noise_density", "accel_bias")
_ENCODER_KEYS = ("counts_per_revolution",)
_FUSION_KEYS = ("crossover_hz", "accel_angle_std", "speed_time_constant", "speed_process_noise",
                "position_process_noise", "heading_std")
_SECTIONS = {"uwb": _UWB_KEYS, "imu": _IMU_KEYS, "encoders": _ENCODER_KEYS, "fusion": _FUSION_KEYS}

_DEG = math.pi / 180.0
_STANDARD_GRAVITY = 9.80665   # [m/s^2] per g of the accelerometer's datasheet units (ug, mg)


@dataclass(frozen=True)
class UwbSettings:
    """UWB two-way ranging, SI units.

    Attributes
    ----------
    anchors : tuple of tuple of float
        Positions [x, y, z] of A0-A3 in the world frame [m].
    tag_height : float
        Distance of the tag from the axle along the body's Z axis [m] (its height above the axle upright).
    rate_hz : float
        Ranging update rate [Hz]: all four ranges are new at each update.
    range_noise : float
        Standard deviation of a range's Gaussian error [m].
    outlier_probability : float
        Probability that a range is a non-line-of-sight outlier.
    outlier_bias : float
        Mean of an outlier's positive bias (exponentially distributed) [m].
    dropout_probability : float
        Probability that a range is missing (NaN).
    """

    anchors: tuple[tuple[float, float, float], ...]
    tag_height: float
    rate_hz: float
    range_noise: float
    outlier_probability: float
    outlier_bias: float
    dropout_probability: float


@dataclass(frozen=True)
class ImuSettings:
    """MPU-6050 gyroscope and accelerometer, SI units.

    Attributes
    ----------
    sample_rate : float
        Output rate [Hz]; the noise of a sample is the density times sqrt(sample_rate / 2).
    mount_height : float
        Distance of the IMU from the axle along the body's Z axis [m].
    gyro_noise_density : float
        [rad/s/sqrt(Hz)].
    gyro_bias : float
        Standard deviation of each axis' bias left after calibration [rad/s].
    gyro_bias_random_walk : float
        Bias random walk [rad/s/sqrt(s)].
    accel_noise_density : float
        [m/s^2/sqrt(Hz)].
    accel_bias : float
        Standard deviation of each axis' bias left after calibration [m/s^2].
    """

    sample_rate: float
    mount_height: float
    gyro_noise_density: float
    gyro_bias: float
    gyro_bias_random_walk: float
    accel_noise_density: float
    accel_bias: float


@dataclass(frozen=True)
class EncoderSettings:
    """Wheel encoders.

    Attributes
    ----------
    counts_per_revolution : int
        Counts per revolution of the wheel (the gearbox output shaft).
    """

    counts_per_revolution: int


@dataclass(frozen=True)
class FusionSettings:
    """The estimators' settings, SI units.

    Attributes
    ----------
    crossover_hz : float
        Crossover of the complementary filter (Fig. 13) [Hz]: tau = 1 / (2 pi crossover_hz).
    accel_angle_std : float
        Standard deviation the tilt Kalman filter assumes for the accelerometer's angle [rad].
    speed_time_constant : float
        Time constant of the first-order filter of the encoders' speeds [s].
    speed_process_noise : float
        The EKF's forward-acceleration white noise [m/s^2/sqrt(Hz)].
    position_process_noise : float
        The EKF's position process noise [m/sqrt(s)].
    heading_std : float
        Standard deviation the EKF assumes for the odometry's heading as a measurement [rad] (wheel slip).
    """

    crossover_hz: float
    accel_angle_std: float
    speed_time_constant: float
    speed_process_noise: float
    position_process_noise: float
    heading_std: float


@dataclass(frozen=True)
class SensorSettings:
    """The ``[sensors]`` tables of a scenario file.

    Attributes
    ----------
    path : Path
    uwb : UwbSettings
    imu : ImuSettings
    encoders : EncoderSettings
    fusion : FusionSettings
    """

    path: Path
    uwb: UwbSettings
    imu: ImuSettings
    encoders: EncoderSettings
    fusion: FusionSettings


def _probability(table: SettingsTable, name: str) -> float:
    return table.within(name, ranges.PROBABILITY, "a probability")


def _anchors(table: SettingsTable) -> tuple[tuple[float, float, float], ...]:
    bounds = ranges.POSITION
    expected = (f"{len(ANCHOR_NAMES)} anchors [[x, y, z], ...] of finite numbers [m], each "
                f"{bounds.text('')[1:]}")
    value = table.get("anchors", expected)
    if not (isinstance(value, list) and len(value) == len(ANCHOR_NAMES) and all(
            isinstance(row, list) and len(row) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(as_float(v))
                    and bounds.holds(as_float(v)) for v in row)
            for row in value)):
        raise table.error("anchors", f"expected {expected}, got {type(value).__name__} {shown_value(value)}")
    anchors = tuple(tuple(float(v) for v in row) for row in value)
    (x0, y0, _), *others = anchors
    if all(abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)) < 1e-9
           for (x1, y1, _), (x2, y2, _) in zip(others, others[1:] + others[:1])):
        raise table.error("anchors", "expected anchors not all on one line (seen from above), "
                                     f"got {shown_value(value)}")
    return anchors


def sensor_settings(top: SettingsTable) -> SensorSettings:
    """The ``[sensors]`` tables of a scenario file's top-level table `top`, validated.

    Parameters
    ----------
    top : SettingsTable
        The whole file (`twip.params.scenarios.load_scenarios` passes its own).

    Returns
    -------
    SensorSettings

    Raises
    ------
    ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry.
    """
    sensors = top.table("sensors", tuple(_SECTIONS))
    uwb, imu, encoders, fusion = (sensors.table(name, keys) for name, keys in _SECTIONS.items())
    return SensorSettings(
        path=top.path,
        uwb=UwbSettings(
            anchors=_anchors(uwb),
            tag_height=uwb.within("tag_height", ranges.TAG_HEIGHT),
            rate_hz=uwb.within("rate_hz", ranges.UWB_RATE),
            range_noise=uwb.within("range_noise", ranges.RANGE_NOISE),
            outlier_probability=_probability(uwb, "outlier_probability"),
            outlier_bias=uwb.within("outlier_bias", ranges.OUTLIER_BIAS),
            dropout_probability=_probability(uwb, "dropout_probability"),
        ),
        imu=ImuSettings(
            sample_rate=imu.within("sample_rate", ranges.IMU_RATE),
            mount_height=imu.within("mount_height", ranges.MOUNT_HEIGHT),
            gyro_noise_density=imu.within("gyro_noise_density", ranges.GYRO_NOISE) * _DEG,
            gyro_bias=imu.within("gyro_bias", ranges.GYRO_BIAS) * _DEG,
            gyro_bias_random_walk=imu.within("gyro_bias_random_walk", ranges.GYRO_WALK) * _DEG,
            accel_noise_density=imu.within("accel_noise_density", ranges.ACCEL_NOISE) * 1e-6 * _STANDARD_GRAVITY,
            accel_bias=imu.within("accel_bias", ranges.ACCEL_BIAS) * 1e-3 * _STANDARD_GRAVITY,
        ),
        encoders=EncoderSettings(counts_per_revolution=encoders.integer(
            "counts_per_revolution", minimum=1, maximum=ranges.MAX_COUNTS_PER_REVOLUTION,
            why="a 16-bit encoder behind a 1000:1 gearbox")),
        fusion=FusionSettings(
            crossover_hz=fusion.within("crossover_hz", ranges.CROSSOVER),
            accel_angle_std=fusion.within("accel_angle_std", ranges.ANGLE_STD),
            speed_time_constant=fusion.within("speed_time_constant", ranges.TIME_CONSTANT),
            speed_process_noise=fusion.within("speed_process_noise", ranges.PROCESS_NOISE),
            position_process_noise=fusion.within("position_process_noise", ranges.PROCESS_NOISE),
            heading_std=fusion.within("heading_std", ranges.ANGLE_STD),
        ),
    )


def load_sensors(path: str | Path | None = None) -> SensorSettings:
    """Read and validate the ``[sensors]`` tables of a scenario file (`sensor_settings`).

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the shipped ``params/scenarios.toml``. Its other sections are not read here
        (`twip.params.scenarios.load_scenarios` reads the whole file, these tables with it).

    Returns
    -------
    SensorSettings

    Raises
    ------
    ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry.
    """
    path = Path(path) if path is not None else DEFAULT_SCENARIOS_PATH
    _, raw = read_toml(path, "scenario file")
    return sensor_settings(SettingsTable(path, raw))


__all__ = ["ANCHOR_NAMES", "EncoderSettings", "FusionSettings", "ImuSettings", "ParamsError", "SensorSettings",
           "UwbSettings", "load_sensors", "sensor_settings"]

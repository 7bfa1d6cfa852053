"""Every value's physical range: what a settings file may hold, each range with its reason.

The readers of ``params/`` refuse a value outside its range in one line that names the range
(`twip.params.settings_table.Range`), so that every value a settings file admits gives bounded time
and memory: no run that cannot end in a day of simulated time, no log that cannot fit in memory, no
product of parameters beyond the double range in generated code or in the stability checks. The
ranges are those of this class of vehicle, widely: from a toy balancing robot to a passenger-
carrying two-wheeler, with margins of a decade or more where the literature sets no sharp end.

Besides the ranges of single values, a run's size joins values of two files (the duration of a
scenario file, the control rate of a control file): `twip.params.run_bounds` bounds each run's
control periods, RK4 steps and logged rows, and those of all a command's runs together.
"""

from __future__ import annotations

import math

from .settings_table import Range

# --- the vehicle (twip.toml, Table 1; SI units) ---------------------------------------------------

#: Physical parameters: from a 1 g toy on 1 mm wheels to a 1 t vehicle on 2 m wheels. The ends keep
#: every product the derivation forms (up to the fourth power of a length times a mass and an inertia)
#: and the baked constants of the generated code within double and float32 range, and the LQR design's
#: linearization well away from underflow (5e-324 kg made it singular).
PARAMETERS = {
    # Surface gravity: from a small moon's (0.1) to beyond Jupiter's (24.8); on Earth 9.78-9.83.
    "g": Range(0.1, 100.0, "m/s^2", "a small moon to beyond Jupiter"),
    # One wheel: a 0.1 g toy wheel to a car's wheel and tyre (about 25 kg), fourfold.
    "M_W": Range(1e-4, 100.0, "kg", "a toy's wheel to a car's"),
    # The body: a toy (1 g) to a car (1 t).
    "m": Range(1e-3, 1e3, "kg", "a toy to a car"),
    # Wheel radius: a 1 mm toy wheel to a mining truck's tyre (about 2 m).
    "r": Range(1e-3, 2.0, "m", "a toy's wheel to a truck's tyre"),
    # Axle to the body's centre of mass: 0.1 mm (a flat toy) to a 10 m mast.
    "l": Range(1e-4, 10.0, "m", "a flat toy to a 10 m mast"),
    # Wheel inertia, about M_W r^2 / 2 at the ends of those ranges (5e-11 to 200), a decade wider.
    "J_W": Range(1e-12, 1e3, "kg m^2", "M_W r^2 / 2 over the mass and radius ranges"),
    # Body inertias, about m l^2 over the mass and length ranges (1e-11 to 1e5).
    "J_theta": Range(1e-12, 1e5, "kg m^2", "m l^2 over the mass and length ranges"),
    "J_delta": Range(1e-12, 1e5, "kg m^2", "m l^2 over the mass and length ranges"),
    # Track width: 1 mm to a 10 m wide carrier.
    "D": Range(1e-3, 10.0, "m", "a toy to a 10 m carrier"),
}
#: The body mass after a mass step (scenarios.toml [inner_study]): the body mass's range.
BODY_MASS = PARAMETERS["m"]

# --- control.toml ----------------------------------------------------------------------------------

#: Control rate: a 1 Hz supervisory loop to a 100 kHz loop (an MCU's balance loop runs 100 Hz-20 kHz;
#: above 100 kHz the period is shorter than one step of the generated laws on a Cortex-M4F).
RATE = Range(1.0, 1e5, "Hz", "a 1 Hz loop to a 100 kHz one")
#: Per-wheel torque limit: 0 (none) to 10 kN m, a car's wheel torque in first gear (about 3 kN m) threefold.
TORQUE_LIMIT = Range(0.0, 1e4, "N m", "0 is none; up to a car's wheel torque")
#: The motor's line at the wheel: a stall torque of 0 (none: an ideal torque source) to the drive
#: limit's 10 kN m, a no-load speed of 0 (only without a line) to 1e4 rad/s (95,000 rpm at the wheel,
#: beyond any geared or direct drive).
STALL_TORQUE = Range(0.0, 1e4, "N m", "0 is none; up to a car's wheel torque")
NO_LOAD_SPEED = Range(0.0, 1e4, "rad/s", "0 only without a motor line; up to 95,000 rpm")
#: The outer loops' |v_d| limit: 0 (none) to 100 m/s, beyond any vehicle of this class.
V_D_LIMIT = Range(0.0, 100.0, "m/s", "0 is none; up to 100 m/s")
#: Every gain of the laws, in its own unit: up to 1e6. A gain of 1e6 turns a 1 um (or 1 urad) error
#: into a 1 N m torque, more than any motor gives on any error a sensor resolves, and the Lyapunov
#: conditions' cubes of gains stay far within the double range (1e308 overflowed there).
GAIN = Range(0.0, 1e6, "", "a 1 um error to 1 N m")
#: Gains that must be > 0 (gamma_1, gamma_2: the adaptation's divisors): (0, 1e6].
POSITIVE_GAIN = Range(0.0, 1e6, "", "a 1 um error to 1 N m", low_open=True)
#: The LQR gains, of either sign.
SIGNED_GAIN = Range(-1e6, 1e6, "", "a 1 um error to 1 N m")
#: LQR weights by Bryson's rule, 1 / (largest acceptable value)^2: from 1e-6 (1 km, 1 krad/s) to 1e12
#: (1 um, 1 urad). A Q weight may be 0 (a state left unweighted); R must be > 0.
LQR_WEIGHT = Range(0.0, 1e12, "", "Bryson's rule for 1 um to 1 km")
LQR_INPUT_WEIGHT = Range(1e-6, 1e12, "", "Bryson's rule for 1 uN m to 1 kN m")
#: The 2-RASMC's r_hat dead zone on |sigma| and its leakage rate [1/s]: 0 to 1e3 (a dead zone wider
#: than any sliding variable the runs reach; a leakage time constant of 1 ms).
DEAD_ZONE = Range(0.0, 1e3, "", "0 to wider than any sliding variable")
LEAKAGE = Range(0.0, 1e3, "1/s", "0 to a 1 ms time constant")

# --- scenarios.toml --------------------------------------------------------------------------------

#: RK4 steps of the plant per control period: 1 to 1000 (1000 takes a 1 Hz loop to 1 ms steps, finer
#: than the plant's fastest time constant of this class; more is time spent on rounding error).
MAX_SUBSTEPS = 1000
#: A run's simulated time: up to a day (a battery charge of this class of vehicle is one to a few hours).
DURATION = Range(0.0, 86400.0, "s", "up to a day", low_open=True)
#: The logged sample period: 10 us (the fastest control period) to a day; it must also lie between
#: the control period and the run's duration (`twip.params.run_bounds`).
LOG_PERIOD = Range(1e-5, 86400.0, "s", "the fastest control period to a day")
#: The tilt a run starts from [rad]: strictly within +-90 deg (beyond, the body lies on the floor).
TILT = Range(-math.pi / 2, math.pi / 2, "rad", "within +-90 deg", low_open=True, high_open=True)
#: The body's bumper (height above the floor and offset from the axle upright) [m]: up to 10 m (the mast).
BUMPER = Range(0.0, 10.0, "m", "up to the 10 m mast", low_open=True)
#: Speeds [m/s]: up to 100 m/s (360 km/h), beyond any wheeled vehicle of this class.
SPEED = Range(0.0, 100.0, "m/s", "up to 360 km/h", low_open=True)
#: The same, of either sign (a commanded v_d, an initial v).
SIGNED_SPEED = Range(-100.0, 100.0, "m/s", "up to 360 km/h")
#: Yaw rates [rad/s] of either sign: up to 100 rad/s (16 turns a second).
SIGNED_YAW_RATE = Range(-100.0, 100.0, "rad/s", "up to 16 turns a second")
#: A time within a run [s] (a saturation time, a mass step's time): 0 to a day.
TIME = Range(0.0, 86400.0, "s", "up to a day")
#: Wheel-floor friction coefficient: (0, 10]; rubber on dry concrete is about 1, racing slicks 1.7.
FRICTION = Range(0.0, 10.0, "", "rubber on concrete is about 1", low_open=True)
#: Wheel speeds relative to the body [rad/s]: up to 1e5 (a million rpm, beyond any gearmotor's output).
WHEEL_SPEED = Range(0.0, 1e5, "rad/s", "up to a million rpm", low_open=True)
#: DC gearmotor datasheet values: supply (0, 1 kV], stall torque (0, 10 kN m], stall current (0, 10 kA],
#: no-load speed (0, 1e5 rad/s]: a 1 V toy motor to an electric car's traction drive, tenfold.
DC_MOTOR = {
    "supply_voltage": Range(0.0, 1e3, "V", "a toy motor to a traction drive", low_open=True),
    "stall_torque": Range(0.0, 1e4, "N m", "a toy motor to a traction drive", low_open=True),
    "stall_current": Range(0.0, 1e4, "A", "a toy motor to a traction drive", low_open=True),
    "no_load_speed": Range(0.0, 1e5, "rad/s", "a toy motor to a traction drive", low_open=True),
}
#: Trajectory sizes (radius, rho, circumradius) [m]: up to 10 km, a test track; the corner radius may be 0.
LENGTH = Range(0.0, 1e4, "m", "up to a 10 km test track", low_open=True)
CORNER = Range(0.0, 1e4, "m", "up to a 10 km test track")
#: The trifolium's angular rate w [rad/s]: up to 100.
ANGULAR_RATE = Range(0.0, 100.0, "rad/s", "up to 16 turns a second", low_open=True)
#: Positions of a start pose or of an anchor [m], each coordinate: within 1000 km of the origin (there
#: a double still resolves 1e-10 m).
POSITION = Range(-1e6, 1e6, "m", "within 1000 km")
#: Headings [rad]: within +-1000 rad (160 turns), so that sin and cos keep 13 digits.
HEADING = Range(-1e3, 1e3, "rad", "within 160 turns")

# --- scenarios.toml [sensors] ----------------------------------------------------------------------

#: Heights of the tag and the IMU along the body's axis [m]: within the 10 m mast.
MOUNT_HEIGHT = Range(-10.0, 10.0, "m", "within the 10 m mast")
TAG_HEIGHT = Range(0.0, 10.0, "m", "within the 10 m mast")
#: Sensor update rates [Hz]: UWB two-way ranging 0.01 Hz to 10 kHz (a DW1000 round takes ~1 ms);
#: an IMU's output 1 Hz to 100 kHz (MEMS output data rates reach 32 kHz).
UWB_RATE = Range(0.01, 1e4, "Hz", "a DW1000 round takes about 1 ms")
IMU_RATE = Range(1.0, 1e5, "Hz", "MEMS output rates reach 32 kHz")
#: Range errors [m]: noise up to 100 m, an outlier's mean bias up to 1 km (beyond, no position fix).
RANGE_NOISE = Range(0.0, 100.0, "m", "beyond, no position fix")
OUTLIER_BIAS = Range(0.0, 1e3, "m", "beyond, no position fix")
#: A probability per range, below 1 (at 1 no range ever arrives).
PROBABILITY = Range(0.0, 1.0, "", "at 1 no range arrives", high_open=True)
#: Gyroscope noise density [deg/s/sqrt(Hz)] up to 10 (MPU-6050: 0.005), bias [deg/s] up to 2000 (the
#: full scale of MEMS gyros), bias random walk [deg/s/sqrt(s)] up to 10; accelerometer noise density
#: [ug/sqrt(Hz)] up to 1e5 (MPU-6050: 400), bias [mg] up to 1000 (1 g).
GYRO_NOISE = Range(0.0, 10.0, "deg/s/sqrt(Hz)", "MPU-6050: 0.005")
GYRO_BIAS = Range(0.0, 2000.0, "deg/s", "a MEMS gyro's full scale")
GYRO_WALK = Range(0.0, 10.0, "deg/s/sqrt(s)", "a consumer MEMS gyro: 0.003")
ACCEL_NOISE = Range(0.0, 1e5, "ug/sqrt(Hz)", "MPU-6050: 400")
ACCEL_BIAS = Range(0.0, 1e3, "mg", "up to 1 g")
#: Encoder counts per wheel revolution: 1 to 1e8 (a 16-bit optical encoder behind a 1000:1 gearbox: 6.6e7).
MAX_COUNTS_PER_REVOLUTION = 100_000_000
#: Estimator settings: the complementary filter's crossover (0, 1 kHz]; standard deviations of angles
#: (0, 10 rad]; the encoders' speed filter's time constant [0, 100 s]; the EKF's process noises (0, 1e3].
CROSSOVER = Range(0.0, 1e3, "Hz", "up to 1 kHz", low_open=True)
ANGLE_STD = Range(0.0, 10.0, "rad", "up to 10 rad", low_open=True)
TIME_CONSTANT = Range(0.0, 100.0, "s", "up to 100 s")
PROCESS_NOISE = Range(0.0, 1e3, "", "up to 1e3", low_open=True)

# --- experiment.toml -------------------------------------------------------------------------------

#: Replicas per estimator set: 2 (a spread needs two) to 100. The true state's replicas run with 1 to
#: `replicas` RK4 steps per period, and every replica's log is kept for the report: 100 pins a
#: spread's size to a few percent, more only adds runs and memory.
MAX_REPLICAS = 100
#: The noise seeds' root: a 64-bit integer (numpy's SeedSequence takes any, but a larger one is no
#: more random and its digits only lengthen the report).
MAX_SEED = 2**64 - 1

"""Helpers of the tests: seeded random operating points and parameter-file variants."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import sympy as sp

from twip.derivation.control_symbols import CONTROLLER_STATE_NAMES, GAIN_NAMES
from twip.params import DEFAULT_PARAMS_PATH
from twip.params.names import Gain
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH
from twip.verify.tolerances import DERIVATION_RTOL, DOUBLE_RTOL, FLOAT32_RTOL, relative_error

__all__ = ["DERIVATION_RTOL", "DOUBLE_RTOL", "FLOAT32_RTOL", "ROOT", "SEEDS", "TABLE_1", "CasadiBackend",
           "copy_checkout", "random_parameters", "random_controller_inputs", "random_point", "relative_error",
           "run_cli", "short_scenarios", "user_environment", "write_params"]

ROOT = Path(__file__).resolve().parent.parent

#: Table 1 of the paper: the shipped parameter file's values, which a user may change; tests whose
#: expected numbers come from the paper use a copy with these values (`table_1_params`).
TABLE_1 = {"g": 9.8, "M_W": 0.03, "m": 2.0, "r": 0.04, "l": 0.1, "J_W": 3.17e-5,
           "J_theta": 0.003, "J_delta": 0.002, "D": 0.17}

#: Seeds of the random states; fixed so that a failure reproduces.
SEEDS = (0, 1, 2, 3, 4)


def random_point(seed: int):
    """A state over the operating range (tilt up to 0.5 rad, speeds up to 1.5 m/s and 2 rad/s)
    and wheel torques up to 0.3 N m."""
    rng = np.random.default_rng(seed)
    state = np.array([
        rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi), rng.uniform(-2, 2),
        rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-0.5, 0.5), rng.uniform(-2, 2),
    ])
    torques = rng.uniform(-0.3, 0.3, size=2)
    return state, torques


def random_controller_inputs(seed: int):
    """A reference (pose, v_r in 0.1..1 m/s, omega_r up to 1 rad/s, their rates up to 0.5), a
    started controller state (every difference term live), and gains in 0.1..2 with a 1 ms period;
    the 2-RASMC form, the source of the reference rates and the anti-windup alternate with the seed,
    the torque limit (0.1..2 N m) binds for some seeds, the motor's line for a third of them and the
    v_d limit for a quarter."""
    rng = np.random.default_rng(3000 + seed)
    r = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(0.1, 1.0, 1), rng.uniform(-1, 1, 1),
                        rng.uniform(-0.5, 0.5, 2)])
    c = np.append(rng.uniform(-1, 1, len(CONTROLLER_STATE_NAMES) - 1), 1.0)
    k = rng.uniform(0.1, 2.0, len(GAIN_NAMES))
    k[Gain.dt] = 1e-3
    k[Gain.rasmc_model_based] = seed % 2
    k[Gain.rasmc_signed] = (seed // 2) % 2
    k[Gain.rates_analytic] = (seed + 1) % 2
    k[Gain.anti_windup] = (seed // 2 + 1) % 2
    # The motor's line binds for a third of the seeds, the v_d limit for a quarter; off otherwise.
    on_line = seed % 3 == 0
    k[Gain.motor_stall_torque] = rng.uniform(0.5, 2.0) if on_line else np.inf
    k[Gain.motor_damping] = rng.uniform(0.005, 0.03) if on_line else 0.0
    k[Gain.v_d_limit] = rng.uniform(0.3, 1.0) if seed % 4 == 1 else np.inf
    return r, c, k


def random_parameters(seed: int, nominal) -> np.ndarray:
    """Table 1 values each scaled by a factor in [0.5, 2]: a different vehicle."""
    rng = np.random.default_rng(1000 + seed)
    return np.asarray(nominal) * rng.uniform(0.5, 2.0, size=len(nominal))


def write_params(path: Path, **changes) -> Path:
    """A copy of the shipped parameter file with some values replaced (None removes a key)."""
    lines = []
    for line in DEFAULT_PARAMS_PATH.read_text().splitlines():
        key = line.split("=")[0].strip() if "=" in line else None
        if key in changes:
            if changes[key] is not None:
                lines.append(f"{key} = {changes[key]}")
            continue
        lines.append(line)
    path.write_text("\n".join(lines) + "\n")
    return path


def copy_checkout(target: Path, cache_dir: Path, host_build: Path | None = None) -> Path:
    """The tracked files of this checkout in `target`, with the derivation cache of `cache_dir`
    (current, so that make there derives nothing); for running make and the README as a user.

    With `host_build`, the copy's compiled libraries (``build/host``, ``build/paper/host``) are that
    folder, shared: a library is compiled once per content.
    """
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True)
    for rel in filter(None, files.stdout.split("\0")):
        if (ROOT / rel).is_file():
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, target / rel)
    shutil.copytree(cache_dir, target / "build" / "derivation")
    for build in (target / "build" / "host", target / "build" / "paper" / "host"):
        if host_build is not None:
            build.parent.mkdir(parents=True, exist_ok=True)
            build.symlink_to(host_build, target_is_directory=True)
    return target


def user_environment(**changes) -> dict[str, str]:
    """This process's environment as a user's shell would have it, without the variables of a make
    that runs the suite (`make test PYTHON=...` would pass its PYTHON on to every make started
    here), with `changes` applied."""
    env = {key: value for key, value in os.environ.items() if key not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    return env | changes


#: Shortened durations of the shipped scenario file: every run of the study, in a second or less.
SHORT_SCENARIOS = {"duration = 30.0": "duration = 0.5", "duration = 62.83185307179586": "duration = 0.5",
                   "duration = 47.35498207690408": "duration = 0.5", "duration = 20.0": "duration = 0.6",
                   "mass_step_time = 10.0": "mass_step_time = 0.3"}


def short_scenarios(path: Path) -> Path:
    """The shipped scenario file with `SHORT_SCENARIOS` applied, written to `path`."""
    text = DEFAULT_SCENARIOS_PATH.read_text()
    for old, new in SHORT_SCENARIOS.items():
        if old not in text:
            raise ValueError(f"{DEFAULT_SCENARIOS_PATH}: '{old}' not found; update SHORT_SCENARIOS")
        text = text.replace(old, new)
    path.write_text(text)
    return path


class CasadiBackend:
    """A simulator backend whose controllers come straight from CasADi Functions of a (possibly
    mutated) SymPy `Model`, with the plant of the generated NumPy backend `plant`: how a test runs
    a broken law in closed loop without regenerating anything."""

    def __init__(self, model, plant):
        from twip.codegen.registry import build_functions

        self.model, self.code, self.xdot, self.dc_motor = model.name, plant.code, plant.xdot, plant.dc_motor
        self._functions = {b.spec.name: b.function for b in build_functions(model, "param", None)}

    def controller(self, name):
        function = self._functions[name]
        return lambda *args: tuple(np.asarray(out, dtype=float).ravel() for out in function(*args))


def control_with(tmp_path: Path, **changes) -> Path:
    """A copy of params/control.toml with `key = value` lines replaced, as a user edits it (keys are
    unique per file): a str is written as TOML text (``'"printed"'``), a number by its repr."""
    import re

    from twip.params.control import DEFAULT_CONTROL_PATH

    text = DEFAULT_CONTROL_PATH.read_text()
    for key, value in changes.items():
        shown = value if isinstance(value, str) else repr(value)
        text, n = re.subn(rf"^{key} = [^#\n]*", f"{key} = {shown}", text, flags=re.MULTILINE)
        assert n == 1, key
    path = tmp_path / "control.toml"
    path.write_text(text)
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """``twip ARGS`` in this process, as `subprocess.run` reports a command: the exit status and what
    it printed (an interpreter start and python-control's 5 s import saved per call; the console
    script itself is tested in its own process by test_cli)."""
    import contextlib
    import io

    from twip.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(list(args))
        except SystemExit as exc:   # argparse: usage errors (2), --help and --version (0)
            status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["twip", *args], status, out.getvalue(), err.getvalue())


def _implemented_functions() -> dict:
    """The derivation's own functions by name: their NumPy `_imp_` (a law with a new one gives a
    NameError in lambdify's function, naming it)."""
    from twip.derivation.angles import half_cos, half_sin, wrap_angle
    from twip.derivation.saturation import saturate, saturated

    return {f.__name__: f._imp_ for f in (saturate, saturated, wrap_angle, half_cos, half_sin)}


def numpy_function(args, expr, cse: bool = True):
    """SymPy's own evaluation of `expr` (`sympy.lambdify` to NumPy), the reference that generated
    code is compared with. The derivation's own functions (`saturate`, ...) are given their NumPy
    implementations by name, rather than found by lambdify's walk, which visits each shared node of
    the laws' DAG once per path. With `cse`, common subexpressions are found once, in SymPy's order
    of discovery rather than its canonical order. Together 11 s -> 2 s for test_control's ten laws,
    2.1 s -> 0.6 s for the Jacobians of test_generated_code; the function computed is the same."""
    return sp.lambdify(args, expr, [_implemented_functions(), "numpy"], use_imps=False,
                       cse=(lambda exprs: sp.cse(exprs, order="none")) if cse else False)

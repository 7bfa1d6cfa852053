"""The estimators of twip.derivation.estimators as generated code: the NumPy module, the host's C
(double and float32) and the firmware's float32 files compute what the host's observers compute
(SymPy lambdified), on the inputs the observers pass during a short noisy run."""

from __future__ import annotations

import ctypes
import importlib

import numpy as np
import pytest

from twip.codegen.generate import DEFAULT_OUT_DIR
from twip.derivation.estimators import ESTIMATORS
from twip.params import load_params
from twip.params.sensors import load_sensors
from twip.simulation.loop.host_build import compile_shared
from twip.simulation.scenarios.scenario_runs import scenario_run
from twip.simulation.sensing import observers as estimation

#: NumPy and C double evaluate the same operations as lambdify in another order: rounding of
#: doubles through up to three Gauss-Newton iterations and 110 EKF steps (conditioning ~1e4).
DOUBLE_RTOL, DOUBLE_ATOL = 1e-9, 1e-9
#: float32: 6e-8 per operation through the same chains; positions of metres, covariances ~1e-4.
FLOAT32_RTOL, FLOAT32_ATOL = 2e-3, 2e-4

pytestmark = pytest.mark.cc


@pytest.fixture(scope="module")
def calls():
    """(estimator name, input arrays, lambdified outputs) of every call of a 0.3 s noisy run of each
    observer, the true state of a 2S-B circle run as the vehicle."""
    recorded = []
    original = estimation.estimator_function

    def recording(name):
        function = original(name)

        def call(*inputs):
            outputs = function(*inputs)
            recorded.append((name, [np.array(a, dtype=float).reshape(-1) for a in inputs], outputs))
            return outputs

        return call

    run = scenario_run("circle", "2S-B", duration=0.3)
    from twip.simulation import NumpyBackend, simulate
    log = simulate(run, NumpyBackend("derived"))
    sensors, params = load_sensors(), load_params()
    estimation.estimator_function = recording
    try:
        for name in ("paper", "least_squares", "kalman"):
            observer = estimation.make_observer(name, sensors, params, 1e-3, seed=7)
            observer.reset(log.state[0])
            for t, x in zip(log.time, log.state):
                observer.estimate(float(t), x, np.zeros_like(x))
    finally:
        estimation.estimator_function = original
    by_name = {}
    for name, inputs, outputs in recorded:
        by_name.setdefault(name, []).append((inputs, outputs))
    return by_name


def _c_function(library, symbol, single):
    real, dtype = (ctypes.c_float, np.float32) if single else (ctypes.c_double, np.float64)

    def call(arrays, sizes):
        args = [np.ascontiguousarray(a, dtype) for a in arrays]
        outs = [np.zeros(n, dtype) for n in sizes]
        getattr(library, symbol)(*(a.ctypes.data_as(ctypes.POINTER(real)) for a in (*args, *outs)))
        return [o.astype(float) for o in outs]

    return call


def test_every_estimator_but_the_printed_form_was_exercised(calls):
    """The observers use every estimator but eq. (42) as printed (kept for the comparison), and
    each was called with new UWB ranges at least once."""
    assert set(calls) == set(ESTIMATORS) - {"uwb_printed"}
    assert all(len(samples) >= 3 for samples in calls.values())


@pytest.mark.parametrize("flavour", ["numpy", "c_double", "c_float32", "firmware"])
def test_generated_estimators_compute_what_the_observers_compute(calls, flavour, host_build):
    generated = DEFAULT_OUT_DIR / "derived"
    single = flavour in ("c_float32", "firmware")
    rtol, atol = (FLOAT32_RTOL, FLOAT32_ATOL) if single else (DOUBLE_RTOL, DOUBLE_ATOL)
    baked = importlib.import_module("twip.generated.derived.baked")
    for name, samples in calls.items():
        if flavour == "numpy":
            function = getattr(baked, name)

            def evaluate(inputs, sizes, function=function):
                out = function(*inputs)
                return [np.asarray(o, dtype=float).reshape(-1) for o in (out if isinstance(out, tuple) else (out,))]
        else:
            if flavour == "firmware":
                source = generated / "firmware" / f"twip_derived_fw_{name}.c"
                library = compile_shared(source, host_build, True, include_dirs=(source.parent,),
                                         depends=(source.parent / "twip_derived_fw.h",))
                symbol = f"twip_derived_fw_{name}"
            else:
                source = generated / ("twip_derived_f32.c" if single else "twip_derived.c")
                library = compile_shared(source, host_build, single)
                symbol = f"twip_derived{'_f32' if single else ''}_{name}"
            evaluate = _c_function(ctypes.CDLL(str(library)), symbol, single)
        for inputs, expected in samples[:: max(1, len(samples) // 40)]:
            got = evaluate(inputs, [len(e) for e in expected])
            for g, e in zip(got, expected):
                np.testing.assert_allclose(g, e, rtol=rtol, atol=atol, err_msg=f"{flavour} {name}")


def test_a_wrong_estimator_breaks_the_agreement(calls):
    """The wrong input: the EKF's output with one covariance entry off by 1 % is not what the
    observer computes (the tolerance can fail)."""
    baked = importlib.import_module("twip.generated.derived.baked")
    inputs, expected = calls["ekf"][-1]
    state, _, _ = baked.ekf(*inputs)
    wrong = np.array(state, dtype=float).reshape(-1)
    wrong[4] *= 1.01
    assert not np.allclose(wrong, expected[0], rtol=DOUBLE_RTOL, atol=DOUBLE_ATOL)


def test_the_makefile_lists_every_controller_and_estimator():
    """Makefile's CONTROLLERS and ESTIMATORS (the firmware's files and objects) are the generated ones."""
    import re

    from twip.params.names import COMBINATIONS
    text = (DEFAULT_OUT_DIR.parent / "Makefile").read_text().replace("\\\n", " ")
    listed = {name: re.search(rf"^{name} := (.*)$", text, re.M).group(1).split()
              for name in ("CONTROLLERS", "ESTIMATORS")}
    assert listed["CONTROLLERS"] == [f"control_{name}" for name in COMBINATIONS]
    assert listed["ESTIMATORS"] == list(ESTIMATORS)

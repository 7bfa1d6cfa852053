"""Every control law of the generated code held to its equation: the pins of tests/law_reference.py
(each equation of (7)-(37) written again there in NumPy, with the documented corrections) at seeded
random points, for both models; and checks of the reference itself."""

from __future__ import annotations

import numpy as np
import pytest

from tests.law_reference import (
    COMBINATIONS,
    PINS,
    SEEDS,
    chain_rule,
    generated_law,
    generated_module,
    outer_law,
    random_operating_point,
    wheel_torques,
)
from twip.params.names import MODEL_NAMES

#: The reference's complex-step chain rule against a central difference along the same motion,
#: step h = 1e-6 s: truncation ~h^2 |d3/dt3| ~ 1e-11, rounding ~1e-16 |v_d| / h ~ 1e-10 relative;
#: 1e-7 is loose on purpose (the check is that the rates move the right variables).
CENTRAL_DIFFERENCE_RTOL = 1e-7


@pytest.fixture(scope="module")
def generated_laws():
    return {model: {name: generated_law(model, name) for name in COMBINATIONS} for model in MODEL_NAMES}


@pytest.mark.parametrize("pin", list(PINS))
@pytest.mark.parametrize("model", MODEL_NAMES)
def test_generated_law_follows_its_equation(generated_laws, model, pin):
    failures = PINS[pin].run(generated_laws[model], model)
    assert not failures, f"{len(failures)} mismatches, the first:\n" + "\n".join(failures[:5])


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_generated_functions_pair_the_laws_of_table_5(model):
    controllers = generated_module(model).CONTROLLERS
    assert {name: tuple(controllers[f"control_{name}"]) for name in COMBINATIONS} == COMBINATIONS


@pytest.mark.parametrize("outer", ["dmlf", "backstepping", "direct"])
def test_the_reference_rates_are_time_derivatives(outer):
    """The complex step of `chain_rule` against a central difference of the outer law along the
    motion (32) and the reference's, omega moving at a held omega_dot (the documented convention)."""
    for seed in SEEDS:
        point = random_operating_point(seed)
        x, r, k = point.x, point.r, point.k
        q = {n: x[n] for n in ("x", "y", "delta", "omega")} | {
            n: r[n] for n in ("x_r", "y_r", "delta_r", "v_r", "omega_r")}
        omega_dot = 0.7
        rates = {"x": x["v"] * np.cos(x["delta"]), "y": x["v"] * np.sin(x["delta"]), "delta": x["omega"],
                 "omega": omega_dot, "x_r": r["v_r"] * np.cos(r["delta_r"]),
                 "y_r": r["v_r"] * np.sin(r["delta_r"]), "delta_r": r["omega_r"], "v_r": r["v_r_dot"],
                 "omega_r": r["omega_r_dot"]}
        h = 1e-6
        for output in (0, 1):
            def law(s, output=output, k=k, omega_dot=omega_dot):
                return outer_law(outer, s, k, omega_dot)[output]
            ahead, behind = ({n: q[n] + sign * h * rates[n] for n in q} for sign in (1, -1))
            expected = (law(ahead) - law(behind)) / (2 * h)
            assert chain_rule(law, q, rates) == pytest.approx(expected, rel=CENTRAL_DIFFERENCE_RTOL, abs=1e-7)


def test_the_points_reach_the_branches(generated_laws):
    """The seeds put the heading error beyond pi (the wrap of (33)) and each wheel's demand above the
    other's (so that a saturation between them limits the left wheel at some point, the right at
    another) for each law the saturation pin covers."""
    points = [random_operating_point(seed) for seed in SEEDS]
    assert any(abs(p.r["delta_r"] - p.x["delta"]) > np.pi for p in points)
    assert any(abs(p.r["delta_r"] - p.x["delta"]) < np.pi for p in points)
    pin = PINS["saturation and anti-windup"]
    for name in pin.combinations:
        points = [random_operating_point(seed, setting) for setting in pin.settings for seed in SEEDS]
        larger = {int(np.argmax(np.abs(wheel_torques(out.diag["tau_omega"], out.diag["tau_v"]))))
                  for out in map(generated_laws["derived"][name], points)}
        assert larger == {0, 1}, name

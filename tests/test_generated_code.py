"""Generated C (double, float32) against the generated NumPy, the CasADi Functions it came from,
and SymPy lambdify of the derivation, at seeded random states; the float32 code's freedom from
double arithmetic; refusal of what cannot be generated."""

from __future__ import annotations

import importlib
import os
import re

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support import (
    DOUBLE_RTOL,
    FLOAT32_RTOL,
    SEEDS,
    numpy_function,
    random_controller_inputs,
    random_parameters,
    random_point,
    relative_error,
)
from twip.codegen import SPECS, CodegenError
from twip.codegen.generate import Group
from twip.codegen.languages import C_DOUBLE, C_FLOAT32
from twip.codegen.registry import build_functions
from twip.codegen.sympy_to_casadi import SympyToCasadi
from twip.derivation.symbols import PARAMETERS, STATE, TORQUES
from twip.verify.host_c import DOUBLE_LIBM, build_and_load, undefined_symbols

pytestmark = pytest.mark.cc

VARIANTS = [(model, flavour, language) for model in ("derived", "paper") for flavour in ("baked", "param")
            for language in (C_DOUBLE, C_FLOAT32)]


def _variant_id(variant):
    model, flavour, language = variant
    return f"{model}-{flavour}-{'f32' if language.single else 'f64'}"


@pytest.fixture(scope="module")
def libraries(host_build, committed_generated):
    """Every variant compiled and loaded; the compilers run side by side (each gcc is a process of
    its own; `compile_shared` locks each library's file)."""
    from concurrent.futures import ThreadPoolExecutor

    sources = {(model, flavour, language.name):
               committed_generated / model / f"{Group(model, flavour).c_prefix(language)}.c"
               for model, flavour, language in VARIANTS}
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        loaded = {key: pool.submit(build_and_load, source, host_build) for key, source in sources.items()}
    return {key: future.result() for key, future in loaded.items()}


@pytest.fixture(scope="module")
def casadi_functions(models, params):
    return {(name, flavour): {b.spec.name: b.function for b in build_functions(
                models[name], flavour, params.vector() if flavour == "baked" else None)}
            for name in models for flavour in ("baked", "param")}


def _inputs(spec, state, torques, seed):
    """Arguments of `spec` (without p): the random state and torques, and for the controllers
    `random_controller_inputs`."""
    r, c, k = random_controller_inputs(seed)
    motor = np.random.default_rng(4000 + seed).uniform([0.2, 5.0], [2.0, 50.0])   # stall torque, no-load speed
    values = {"x": state, "u": torques, "r": r, "c": c, "k": k, "motor": motor}
    return tuple(values[port.name] for port in spec.inputs)


def _parameters(flavour, seed, params):
    """Nominal values for baked code; a different random vehicle per seed for the param flavour."""
    return np.array(params.vector()) if flavour == "baked" else random_parameters(seed, params.vector())


@pytest.mark.parametrize("variant", VARIANTS, ids=_variant_id)
@pytest.mark.parametrize("seed", SEEDS)
def test_c_equals_numpy_and_casadi(variant, seed, libraries, casadi_functions, params):
    model, flavour, language = variant
    library = libraries[(model, flavour, language.name)]
    numpy_code = importlib.import_module(f"twip.generated.{model}.{flavour}")
    state, torques = random_point(seed)
    p = _parameters(flavour, seed, params)
    extra = (p,) if flavour == "param" else ()
    tolerance = FLOAT32_RTOL if language.single else DOUBLE_RTOL
    for spec in SPECS:
        args = _inputs(spec, state, torques, seed) + extra
        c_out = library.call(spec.name, *args)
        py_out = getattr(numpy_code, spec.name)(*args)
        py_out = py_out if isinstance(py_out, tuple) else (py_out,)
        ca_out = casadi_functions[(model, flavour)][spec.name](*args)
        ca_out = ca_out if isinstance(ca_out, tuple) else (ca_out,)
        for (port, _), c_value, py_value, ca_value in zip(spec.outputs, c_out, py_out, ca_out):
            reference = np.asarray(ca_value, dtype=float).ravel()
            assert relative_error(np.ravel(py_value), reference) <= DOUBLE_RTOL, (spec.name, port.name)
            assert relative_error(c_value, reference) <= tolerance, (spec.name, port.name)


@pytest.mark.parametrize("variant", VARIANTS, ids=_variant_id)
@pytest.mark.parametrize("seed", SEEDS)
def test_c_equals_lambdify_of_the_derivation(variant, seed, libraries, lambdified, params):
    model, flavour, language = variant
    library = libraries[(model, flavour, language.name)]
    state, torques = random_point(seed)
    p = _parameters(flavour, seed, params)
    extra = (p,) if flavour == "param" else ()
    tolerance = FLOAT32_RTOL if language.single else DOUBLE_RTOL
    exact = lambdified[model]
    (xdot,) = library.call("xdot", state, torques, *extra)
    f, g = library.call("fg", state, *extra)
    (M_bar,) = library.call("mass_matrix", state, *extra)
    assert relative_error(xdot, np.ravel(exact["xdot"](state, torques, p))) <= tolerance
    assert relative_error(f, np.ravel(exact["f"](state, torques, p))) <= tolerance
    assert relative_error(g, np.ravel(exact["g"](state, torques, p))) <= tolerance
    assert relative_error(M_bar, np.ravel(exact["M_bar"](state, torques, p))) <= tolerance


@pytest.fixture(scope="module")
def exact_jacobians(models):
    out = {}
    for name, model in models.items():
        args = (sp.Matrix(STATE), sp.Matrix(TORQUES), sp.Matrix(PARAMETERS))
        out[name] = (numpy_function(args, model["xdot"].jacobian(sp.Matrix(STATE)), cse=False),
                     numpy_function(args, model["xdot"].jacobian(sp.Matrix(TORQUES)), cse=False))
    return out


@pytest.mark.parametrize("model", ["derived", "paper"])
@pytest.mark.parametrize("seed", SEEDS)
def test_linearization_equals_sympy_jacobian(model, seed, libraries, exact_jacobians, params):
    library = libraries[(model, "param", C_DOUBLE.name)]
    state, torques = random_point(seed)
    p = random_parameters(seed, params.vector())
    A, B = library.call("linearization", state, torques, p)
    dA, dB = exact_jacobians[model]
    assert relative_error(A, np.ravel(dA(state, torques, p))) <= DOUBLE_RTOL
    assert relative_error(B, np.ravel(dB(state, torques, p))) <= DOUBLE_RTOL


@pytest.mark.parametrize("model", ["derived", "paper"])
@pytest.mark.parametrize("flavour", ["baked", "param"])
def test_float32_library_calls_no_double_libm(model, flavour, libraries):
    library = libraries[(model, flavour, C_FLOAT32.name)]
    imported = undefined_symbols(library.library)
    assert not imported & DOUBLE_LIBM, imported & DOUBLE_LIBM
    assert imported & {"sinf", "cosf", "sincosf"}, "expected single-precision libm calls"


_DOUBLE_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*|\.\d+|\d+(?=[eE]))([eE][+-]?\d+)?(?![\w.])")


@pytest.mark.parametrize("model", ["derived", "paper"])
@pytest.mark.parametrize("flavour", ["baked", "param"])
def test_float32_source_has_no_double_literal_or_type(model, flavour, committed_generated):
    prefix = Group(model, flavour).c_prefix(C_FLOAT32)
    for suffix in (".c", ".h"):
        text = (committed_generated / model / f"{prefix}{suffix}").read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # the banner and doc comments
        assert not _DOUBLE_LITERAL.findall(code), _DOUBLE_LITERAL.findall(code)[:5]
        assert not re.search(r"\bdouble\b", code)
        assert re.search(r"\d\.?\d*(e[+-]?\d+)?f\b", code) or suffix == ".h"


def test_double_literal_pattern_catches_what_it_should():
    assert _DOUBLE_LITERAL.findall("w = 0.5; z = 1e-05; q = 2.;")
    assert not _DOUBLE_LITERAL.findall("w = 0.5f; z = 1e-05f; w12 = x[3];")


def test_unmapped_symbol_is_refused():
    a, b = sp.symbols("a b")
    converter = SympyToCasadi({a: ca.SX.sym("a")})
    with pytest.raises(CodegenError, match="b is missing from the argument sequences"):
        converter.matrix(sp.Matrix([a + sp.sin(b)]), "test")


def test_common_subexpressions_are_shared():
    """sin(theta) in two outputs is one node of the graph, evaluated once."""
    t = sp.Symbol("t")
    converter = SympyToCasadi({t: ca.SX.sym("t")})
    column = converter.matrix(sp.Matrix([sp.sin(t) * 2, sp.sin(t) + 1]), "test")
    function = ca.Function("f", [ca.symvar(column)[0]], [column], {"cse": True})
    sines = [k for k in range(function.n_instructions()) if function.instruction_id(k) == ca.OP_SIN]
    assert len(sines) == 1


_finite = dict(allow_nan=False, allow_infinity=False)
_states = st.tuples(*[st.floats(-10, 10, **_finite)] * 6, st.floats(-1.2, 1.2, **_finite),
                    st.floats(-10, 10, **_finite))
_torques = st.tuples(st.floats(-2, 2, **_finite), st.floats(-2, 2, **_finite))
_scales = st.tuples(*[st.floats(0.25, 4.0, **_finite)] * 9)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(state=_states, torques=_torques, scales=_scales)
def test_param_c_equals_numpy_anywhere(libraries, params, state, torques, scales):
    """Beyond the seeded points: any state with |theta| < 1.2 rad, any torques, any vehicle with
    parameters 0.25x..4x Table 1."""
    from twip.generated.derived import param as numpy_code

    x = np.array(state)
    u, p = np.array(torques), np.array(params.vector()) * np.array(scales)
    (c_value,) = libraries[("derived", "param", C_DOUBLE.name)].call("xdot", x, u, p)
    assert relative_error(c_value, numpy_code.xdot(x, u, p)) <= DOUBLE_RTOL

"""The firmware's own float32 sin/cos and tanh (codegen/templates/firmware.h.in), compiled on the
host from the generated header, against double-precision NumPy."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
HEADER = ROOT / "generated" / "derived" / "firmware" / "twip_derived_fw.h"
#: float32 has a unit roundoff of 6e-8: Cephes' polynomials give about 1 ulp, the three-part
#: reduction adds about one more for |x| up to 8192 (n pi/2 exact to 2^-24 relative of r).
SINCOS_ATOL = 2.5e-7
#: tanh: the polynomial (about 1 ulp) below 0.625, then 1 - 2 / (expf + 1) (expf 1 ulp, one division).
TANH_ATOL = 2.5e-7

pytestmark = pytest.mark.cc


@pytest.fixture(scope="module")
def helpers(tmp_path_factory):
    folder = tmp_path_factory.mktemp("firmware-helpers")
    source = folder / "helpers.c"
    source.write_text('#include "twip_derived_fw.h"\n'
                      "void sincos_all(const float *x, float *s, float *c, int n)\n"
                      "{ for (int i = 0; i < n; ++i) twip_derived_fw_sincosf(x[i], &s[i], &c[i]); }\n"
                      "void tanh_all(const float *x, float *t, int n)\n"
                      "{ for (int i = 0; i < n; ++i) t[i] = twip_derived_fw_tanhf(x[i]); }\n")
    library = folder / "libhelpers.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wconversion",
                    "-fno-math-errno", "-shared", "-fPIC", f"-I{HEADER.parent}", str(source), "-o", str(library),
                    "-lm"], check=True)
    return ctypes.CDLL(str(library))


def _call(function, x, outputs):
    x = np.ascontiguousarray(x, np.float32)
    results = [np.empty_like(x) for _ in range(outputs)]
    pointer = ctypes.POINTER(ctypes.c_float)
    function(x.ctypes.data_as(pointer), *(r.ctypes.data_as(pointer) for r in results), ctypes.c_int(len(x)))
    return results


def test_sincos_is_float32_accurate_over_the_reduced_range(helpers):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-4, 4, 20000), rng.uniform(-8192, 8192, 20000),
                        np.arange(-64, 65) * np.float32(np.pi / 4), [0.0, -0.0, 1e-30]]).astype(np.float32)
    s, c = _call(helpers.sincos_all, x, 2)
    exact = x.astype(np.float64)
    assert np.abs(s - np.sin(exact)).max() <= SINCOS_ATOL
    assert np.abs(c - np.cos(exact)).max() <= SINCOS_ATOL


def test_sincos_falls_back_beyond_the_range_and_keeps_nan(helpers):
    x = np.array([1e5, -3e7, 1e30, np.inf, -np.inf, np.nan], np.float32)
    s, c = _call(helpers.sincos_all, x, 2)
    finite = np.isfinite(x)
    exact = x[finite].astype(np.float64)   # libm's sinf, cosf reduce exactly: float32-accurate at any size
    assert np.abs(s[finite] - np.sin(exact)).max() <= SINCOS_ATOL
    assert np.abs(c[finite] - np.cos(exact)).max() <= SINCOS_ATOL
    assert np.isnan(s[~finite]).all() and np.isnan(c[~finite]).all()


def test_tanh_is_float32_accurate_and_saturates(helpers):
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-1, 1, 20000), rng.uniform(-12, 12, 20000), [0.625, -0.625, 9.0, -9.0, 0.0]])
    (t,) = _call(helpers.tanh_all, x, 1)
    assert np.abs(t - np.tanh(x.astype(np.float32).astype(np.float64))).max() <= TANH_ATOL
    (special,) = _call(helpers.tanh_all, np.array([np.inf, -np.inf, 1e30, np.nan], np.float32), 1)
    assert list(special[:3]) == [1.0, -1.0, 1.0] and np.isnan(special[3])


def test_a_wrong_polynomial_is_caught(helpers, tmp_path):
    """The wrong input: the header with one coefficient of the sine off by 1 % fails the bound."""
    header = tmp_path / "twip_derived_fw.h"
    header.write_text(HEADER.read_text().replace("8.3321608736e-3f", "8.4154824823e-3f"))
    source = tmp_path / "s.c"
    source.write_text('#include "twip_derived_fw.h"\nvoid sincos_all(const float *x, float *s, float *c, int n)\n'
                      "{ for (int i = 0; i < n; ++i) twip_derived_fw_sincosf(x[i], &s[i], &c[i]); }\n")
    library = tmp_path / "libs.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fno-math-errno", "-shared", "-fPIC", f"-I{tmp_path}", str(source),
                    "-o", str(library), "-lm"], check=True)
    x = np.linspace(-0.78, 0.78, 1001, dtype=np.float32)
    s, _ = _call(ctypes.CDLL(str(library)).sincos_all, x, 2)
    assert np.abs(s - np.sin(x.astype(np.float64))).max() > SINCOS_ATOL

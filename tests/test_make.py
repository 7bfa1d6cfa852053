"""make as a user runs it, in a copy of the checkout: a bad parameter file costs no committed file,
and `make generate` repairs generated/ whatever its timestamps say."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.support import copy_checkout, user_environment, write_params
from twip.derivation.cache import default_cache_dir

pytestmark = [pytest.mark.slow, pytest.mark.cc]  # make and the twip CLI; `make` compiles the generated C


@pytest.fixture
def checkout(tmp_path, models, host_build) -> Path:
    """A copy of the checkout (`models` makes sure its derivation cache is current)."""
    return copy_checkout(tmp_path / "checkout", default_cache_dir(), host_build)


def _make(checkout: Path, *targets: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", f"PYTHON={sys.executable}", *targets], cwd=checkout,
                          capture_output=True, text=True, env=user_environment())


def _generated(checkout: Path) -> dict[str, bytes]:
    return {str(p.relative_to(checkout)): p.read_bytes() for p in (checkout / "generated").rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


@pytest.mark.parametrize("edit, key", [({"m": "-1"}, "m"), ({"mu": "0.5"}, "mu")])
def test_a_bad_parameter_file_leaves_every_generated_file(checkout, edit, key):
    params = checkout / "params" / "twip.toml"
    if key == "mu":
        params.write_text(params.read_text() + "mu = 0.5\n")
    else:
        write_params(params, **edit)
    before = _generated(checkout)
    result = _make(checkout)
    assert result.returncode != 0
    assert f"twip: error: params/twip.toml: key '{key}': " in result.stderr
    assert "Deleting file" not in result.stdout + result.stderr
    assert _generated(checkout) == before


def test_make_generate_rebakes_files_made_from_another_parameter_file(checkout, tmp_path):
    """`twip generate --params OTHER --out generated` leaves files newer than params/twip.toml;
    `make` then fails naming the values and the fix, and `make generate` restores generated/."""
    before = _generated(checkout)
    other = write_params(tmp_path / "heavy.toml", m=7.5)
    subprocess.run([sys.executable, "-m", "twip", "generate", "--params", str(other), "--out", "generated",
                    "--model", "paper", "--flavour", "baked"], cwd=checkout, check=True, capture_output=True)
    assert _generated(checkout) != before
    failed = _make(checkout)
    assert failed.returncode != 0
    assert "m = 7.5 there" in failed.stderr and "run `twip generate --params params/twip.toml" in failed.stderr
    repaired = _make(checkout, "generate")
    assert repaired.returncode == 0, repaired.stderr
    assert _generated(checkout) == before

"""The derivation's on-disk artefact, keyed by a hash of the derivation source.

`load_model` returns the cached expressions when the artefact's recorded source hash matches the
current source, and runs the (slow) SymPy derivation only otherwise. Parameter values are not an
input of the derivation, so a change of the parameter file never reruns it.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import sympy as sp

from . import derived_model, paper_model
from .files import write_atomically
from .model import MODEL_NAMES, Model

_PACKAGE_DIR = Path(__file__).resolve().parent
_PROJECT_ROOT = _PACKAGE_DIR.parent
_LOADER = _PROJECT_ROOT / "params" / "loader.py"

_BUILDERS = {"derived": derived_model.derive, "paper": paper_model.build}


def source_files() -> list[Path]:
    """Files whose content defines the derivation: every module of this package and the
    parameter loader (it fixes the parameter names and their order)."""
    files = sorted(_PACKAGE_DIR.glob("*.py"))
    if _LOADER.exists():
        files.append(_LOADER)
    return files


def source_hash() -> str:
    """SHA-256 over the names and bytes of `source_files` and the SymPy version."""
    digest = hashlib.sha256(f"sympy {sp.__version__}\n".encode())
    for path in source_files():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def default_cache_dir() -> Path:
    """``build/derivation`` of the checkout, else ``$TWIP_CACHE_DIR`` or ``~/.cache/twip``."""
    if "TWIP_CACHE_DIR" in os.environ:
        return Path(os.environ["TWIP_CACHE_DIR"])
    if (_PROJECT_ROOT / "pyproject.toml").exists():
        return _PROJECT_ROOT / "build" / "derivation"
    return Path.home() / ".cache" / "twip" / "derivation"


def artefact_path(model: str, cache_dir: Path | None = None) -> Path:
    return (cache_dir or default_cache_dir()) / f"{model}.json"


def _check_model_name(model: str):
    if model not in MODEL_NAMES:
        raise ValueError(f"model '{model}': expected one of {', '.join(MODEL_NAMES)}")


def cached_hash(model: str, cache_dir: Path | None = None) -> str | None:
    """Source hash recorded in the artefact, or None when there is none or it is unreadable."""
    try:
        return json.loads(artefact_path(model, cache_dir).read_text())["derivation_sha256"]
    except (OSError, ValueError, KeyError):
        return None


def load_model(model: str = "derived", cache_dir: Path | None = None) -> Model:
    """The symbolic `Model`, from the cache when it is current, else derived and cached.

    Parameters
    ----------
    model : {"derived", "paper"}
    cache_dir : Path, optional
        Default `default_cache_dir()`.
    """
    _check_model_name(model)
    path = artefact_path(model, cache_dir)
    current = source_hash()
    if cached_hash(model, cache_dir) == current:
        stored = json.loads(path.read_text())["expressions"]
        return Model(model, {key: sp.sympify(text) for key, text in stored.items()})
    result = _BUILDERS[model]()
    write_atomically(path, json.dumps({
        "model": model,
        "derivation_sha256": current,
        "expressions": {key: sp.srepr(value) for key, value in result.expressions.items()},
    }, indent=1, sort_keys=True) + "\n")
    return result


def ensure_current(model: str, cache_dir: Path | None = None) -> bool:
    """Derive `model` into the cache unless it is current; True when it had to derive."""
    _check_model_name(model)
    if cached_hash(model, cache_dir) == source_hash():
        artefact_path(model, cache_dir).touch()  # so make sees it as newer than its sources
        return False
    load_model(model, cache_dir)
    return True



"""The derivation's artefacts on disk, in two stages, each keyed by a hash of what it reads.

1. **dynamics**: M, V, G, B, M_bar, ..., f, g and the plant right-hand side of one model variant,
   from the Lagrangian (about a second of SymPy for the derived model) or the printed equations.
2. **laws**: every controller of `control_laws.COMBINATIONS`, built from that model's f and g, and
   the DC-motor model of `dc_motor`.

A stage's hash covers the SymPy version, the names its symbols are made from, and the bytes of the
modules it runs, and the laws' hash covers the dynamics' hash too. Editing a control law thus
reruns the laws stage only; a parameter file is the input of neither. `load_model` returns the
stored expressions when both hashes match and derives what is missing or stale otherwise;
within one process a loaded model is kept in memory. The artefacts are pickled by
`unevaluated.dumps`: loading rebuilds each expression as it was stored, without SymPy evaluating
its functions again (which took seconds for the laws and could change their form).
"""

from __future__ import annotations

import hashlib
import os
import pickle
import sys
from pathlib import Path

import sympy as sp

from ..atomic import atomic_path
from ..params.names import PARAMETER_NAMES, STATE_NAMES, TORQUE_NAMES, check_model_name
from ..signing import signature_path, signed_bytes, write_signature
from . import derived_model, paper_model
from .model import Model
from .unevaluated import dumps

_PACKAGE_DIR = Path(__file__).resolve().parent
_PROJECT_ROOT = _PACKAGE_DIR.parent

#: Modules whose code each model's dynamics run, beside the shared ones (the exact trigonometric
#: reduction and the unevaluated substitution serve both stages; `cache.py` writes with the latter).
_COMMON_SOURCES = ("symbols.py", "model.py", "state_space.py", "trig.py", "unevaluated.py")
DYNAMICS_SOURCES = {
    "derived": _COMMON_SOURCES + ("lagrange_dalembert.py", "twip_mechanics.py", "derived_model.py"),
    "paper": _COMMON_SOURCES + ("paper_model.py",),
}
#: Modules of the control laws (and of the motor model the laws' stage carries, and of the estimators,
#: which the code generator builds beside the laws).
LAW_SOURCES = ("control_symbols.py", "control_laws.py", "angles.py", "saturation.py", "dc_motor.py",
               "estimators.py")
STAGES = ("dynamics", "laws")

_BUILDERS = {"derived": derived_model.derive, "paper": paper_model.build}
_MEMORY: dict[tuple[str, str, str, str], Model] = {}
#: Cache files refused in this process (said once each).
_REFUSED: set[str] = set()


def _digest(*parts: str, files=()) -> str:
    digest = hashlib.sha256("\n".join(parts).encode())
    for name in files:
        digest.update(name.encode() + b"\0" + (_PACKAGE_DIR / name).read_bytes() + b"\0")
    return digest.hexdigest()


def dynamics_hash(model: str) -> str:
    """SHA-256 of what the dynamics stage of `model` reads."""
    check_model_name(model)
    return _digest(f"sympy {sp.__version__}", f"model {model}", repr(PARAMETER_NAMES), repr(STATE_NAMES),
                   repr(TORQUE_NAMES), files=DYNAMICS_SOURCES[model])


def laws_hash(model: str) -> str:
    """SHA-256 of what the laws stage of `model` reads: its dynamics and the law modules."""
    return _digest(dynamics_hash(model), files=LAW_SOURCES)


def source_files(model: str | None = None) -> list[Path]:
    """The modules of both stages (of one model, or of all)."""
    models = (model,) if model else tuple(DYNAMICS_SOURCES)
    names = sorted({n for m in models for n in DYNAMICS_SOURCES[m]} | set(LAW_SOURCES))
    return [_PACKAGE_DIR / name for name in names]


def default_cache_dir() -> Path:
    """``$TWIP_CACHE_DIR``, else ``build/derivation`` of the checkout, else ``~/.cache/twip``."""
    if "TWIP_CACHE_DIR" in os.environ:
        return Path(os.environ["TWIP_CACHE_DIR"])
    if (_PROJECT_ROOT / "pyproject.toml").exists():
        return _PROJECT_ROOT / "build" / "derivation"
    return Path.home() / ".cache" / "twip" / "derivation"


def artefact_path(model: str, stage: str, cache_dir: Path | None = None) -> Path:
    """``<cache>/<model>-<stage>.pickle``."""
    if stage not in STAGES:
        raise ValueError(f"stage '{stage}': expected one of {', '.join(STAGES)}")
    return Path(cache_dir or default_cache_dir()) / f"{check_model_name(model)}-{stage}.pickle"


def _stage_hash(model: str, stage: str) -> str:
    return dynamics_hash(model) if stage == "dynamics" else laws_hash(model)


def _read(model: str, stage: str, cache_dir: Path | None) -> dict | None:
    """The stored expressions of a stage when its recorded hash is current, else None.

    A pickle runs code as it loads, so nothing is unpickled that this user's own derivation did not
    sign (`twip.signing`): a crafted or foreign file is refused with one line on stderr, before any
    of it runs, and derived again."""
    path = artefact_path(model, stage, cache_dir)
    if not path.exists():
        return None
    data = signed_bytes(path)
    if data is None:
        if str(path) not in _REFUSED:
            _REFUSED.add(str(path))
            print(f"twip: {path}: not written by this user's derivation (no signature of ours); refusing it "
                  "and deriving again", file=sys.stderr, flush=True)
        return None
    try:
        stored = pickle.loads(data)
    except Exception:   # our own file, of another SymPy or of code since renamed: stale, derive again
        return None
    if not isinstance(stored, dict) or stored.get("hash") != _stage_hash(model, stage):
        return None
    return stored["expressions"]


def _write(model: str, stage: str, cache_dir: Path | None, expressions: dict):
    record = {"model": model, "stage": stage, "hash": _stage_hash(model, stage), "expressions": expressions}
    path = artefact_path(model, stage, cache_dir)
    signature_path(path).unlink(missing_ok=True)   # the old signature goes first: never one over new bytes
    with atomic_path(path) as temporary:
        temporary.write_bytes(dumps(record))
    write_signature(path)


def _laws(dynamics: dict) -> dict:
    from .control_laws import control_expressions  # imported late: only when the laws are stale
    from .dc_motor import motor_expressions

    return control_expressions(dynamics["f"], dynamics["g"]) | motor_expressions()


def current_stages(model: str, cache_dir: Path | None = None) -> dict[str, bool]:
    """Whether each stage's artefact is current."""
    return {stage: _read(model, stage, cache_dir) is not None for stage in STAGES}


def load_dynamics(model: str = "derived", cache_dir: Path | None = None) -> Model:
    """The dynamics of `model` alone (no control laws), derived and stored unless current."""
    expressions = _read(model, "dynamics", cache_dir)
    if expressions is None:
        expressions = _BUILDERS[model]().expressions
        _write(model, "dynamics", cache_dir, expressions)
    return Model(model, expressions)


def load_model(model: str = "derived", cache_dir: Path | None = None) -> Model:
    """The symbolic `Model` with its control laws, from the cache when it is current.

    Parameters
    ----------
    model : {"derived", "paper"}
    cache_dir : Path, optional
        Default `default_cache_dir()`.
    """
    key = (check_model_name(model), str(Path(cache_dir or default_cache_dir()).resolve()), dynamics_hash(model),
           laws_hash(model))
    if key in _MEMORY:
        return _MEMORY[key]
    dynamics = load_dynamics(model, cache_dir).expressions
    laws = _read(model, "laws", cache_dir)
    if laws is None:
        laws = _laws(dynamics)
        _write(model, "laws", cache_dir, laws)
    _MEMORY[key] = result = Model(model, dynamics | laws)
    return result


def ensure_current(model: str, cache_dir: Path | None = None) -> list[str]:
    """Derive the stale stages of `model` into the cache; returns the stages that were derived.

    Current artefacts are touched, so that make sees them as newer than their sources.
    """
    stale = [stage for stage, current in current_stages(model, cache_dir).items() if not current]
    if stale:
        load_model(model, cache_dir)
    for stage in STAGES:
        if stage not in stale:
            artefact_path(model, stage, cache_dir).touch()
    return stale

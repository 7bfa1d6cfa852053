"""Generate the code of generated/ for chosen models and flavours, skipping what is up to date.

Outputs come in groups of one model and flavour (C double, C float32 and NumPy from the same
CasADi Functions). A group is regenerated when any of its files records an input digest other than
the current one (see `banner`); current files are only touched, so that make sees them as newer
than their prerequisites. Every stale group is rendered in memory before the first file is written,
and each file is written to a temporary path and renamed, so a failure leaves nothing half-written.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..atomic import write_text
from ..derivation import MODEL_NAMES, dynamics_hash, laws_hash, load_model
from ..derivation.estimators import ESTIMATORS
from ..derivation.symbols import PARAMETERS
from ..params import PhysicalParams
from ..params.names import (
    COMBINATIONS,
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    GAIN_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
    TORQUE_NAMES,
    check_model_name,
)
from .banner import Inputs, c_banner, codegen_hash, python_banner, recorded_digest
from .emit_c import emit_c
from .emit_firmware import firmware_sources
from .emit_interval import INTERVAL, emit_interval
from .emit_python import emit_python
from .flavours import FLAVOURS, c_prefix, check_flavour
from .languages import C_DOUBLE, C_FLOAT32, C_FLOAT32_FIRMWARE, NUMPY, Language
from .registry import build_functions, estimator_specs

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT_DIR = PROJECT_ROOT / "generated"

_FLAVOUR_TEXT = {"baked": "parameter values baked in as constants",
                 "param": "parameters as a run-time input p",
                 "firmware": "the firmware's laws, parameter values baked in",
                 "interval": "interval enclosures over boxes, parameters as a run-time input p"}


@dataclass(frozen=True)
class Group:
    model: str
    flavour: str

    def c_prefix(self, language: Language) -> str:
        """The C prefix of this group's files in `language` (`twip.codegen.flavours.c_prefix`)."""
        return c_prefix(self.model, self.flavour, language.single)

    def files(self) -> dict[str, Language]:
        """Paths relative to the output folder, and the language of each."""
        if self.flavour == "interval":
            return {f"{self.model}/interval.py": INTERVAL}
        if self.flavour == "firmware":
            prefix = self.c_prefix(C_FLOAT32_FIRMWARE)
            names = ([prefix] + [f"{prefix}_control_{name}" for name in COMBINATIONS]
                     + [f"{prefix}_{name}" for name in ESTIMATORS])
            return {f"{self.model}/firmware/{name}{'.h' if name == prefix else '.c'}": C_FLOAT32_FIRMWARE
                    for name in names}
        result = {}
        for language in (C_DOUBLE, C_FLOAT32):
            prefix = self.c_prefix(language)
            result[f"{self.model}/{prefix}.h"] = language
            result[f"{self.model}/{prefix}.c"] = language
        result[f"{self.model}/{self.flavour}.py"] = NUMPY
        return result

    def inputs(self, language: Language, params: PhysicalParams) -> Inputs:
        """What a file of this group in `language` is made from (its banner's `Inputs`)."""
        baked = self.flavour in ("baked", "firmware")
        return Inputs(
            model=self.model, flavour=self.flavour, target=language.name,
            dynamics_sha256=dynamics_hash(self.model), laws_sha256=laws_hash(self.model),
            codegen_sha256=codegen_hash(),
            parameter_values=tuple(params.values.items()) if baked else None,
        )


def all_groups(models=MODEL_NAMES, flavours=FLAVOURS) -> list[Group]:
    """Every group of `models` x `flavours` (each name once, in the order given)."""
    models = [check_model_name(m) for m in dict.fromkeys(models)]
    flavours = [check_flavour(f) for f in dict.fromkeys(flavours)]
    return [Group(m, f) for m in models for f in flavours]


def stale_files(group: Group, params: PhysicalParams, out_dir: Path) -> list[str]:
    """Files of `group` whose recorded input digest differs from the current one (or are missing)."""
    return [rel for rel, language in group.files().items()
            if recorded_digest(out_dir / rel) != group.inputs(language, params).digest()]


def render(group: Group, params: PhysicalParams) -> dict[str, str]:
    """Text of every file of `group` (kept for the process: a staleness check after a generation,
    or two checks, render each group once)."""
    key = (group.model, group.flavour, params.values_sha256 if group.flavour in ("baked", "firmware") else None,
           dynamics_hash(group.model), laws_hash(group.model))
    if key not in _RENDERED:
        _RENDERED[key] = _render(group, params)
    return dict(_RENDERED[key])


_RENDERED: dict[tuple, dict[str, str]] = {}


def _built(model: str, flavour: str, params: PhysicalParams):
    """The CasADi Functions of one model and flavour, built once per process and inputs (the baked
    flavour's serve the firmware's group too)."""
    values = tuple(params.vector()) if flavour == "baked" else None
    key = (model, flavour, values, dynamics_hash(model), laws_hash(model))
    if key not in _BUILT:
        _BUILT[key] = build_functions(load_model(model), flavour, list(values) if values else None)
    return _BUILT[key]


_BUILT: dict[tuple, list] = {}


def _render(group: Group, params: PhysicalParams) -> dict[str, str]:
    if group.flavour == "firmware":
        language = C_FLOAT32_FIRMWARE
        files = firmware_sources(group.model, params, language, c_banner(group.inputs(language, params)),
                                 _built(group.model, "baked", params))
        return {f"{group.model}/firmware/{name}": text for name, text in files.items()}
    baked = group.flavour == "baked"
    functions = _built(group.model, "param" if group.flavour == "interval" else group.flavour, params)
    texts = {}
    for rel, language in group.files().items():
        inputs = group.inputs(language, params)
        if language is NUMPY or language is INTERVAL:
            constants = {"MODEL": group.model, "FLAVOUR": group.flavour,
                         "STATE": STATE_NAMES, "INPUTS": TORQUE_NAMES,
                         "PARAMETERS": tuple(str(s) for s in PARAMETERS),
                         "REFERENCE": REFERENCE_NAMES, "CONTROLLER_STATE": CONTROLLER_STATE_NAMES,
                         "GAINS": GAIN_NAMES, "DIAGNOSTICS": DIAGNOSTIC_NAMES,
                         "CONTROLLERS": {f"control_{name}": laws for name, laws in COMBINATIONS.items()},
                         "ESTIMATORS": {spec.name: (tuple(port.size for port in spec.inputs),
                                                    tuple(port.size for port, _ in spec.outputs))
                                        for spec in estimator_specs()}}
            if baked:
                constants["PARAMETER_VALUES"] = dict(zip(constants["PARAMETERS"], params.vector()))
            doc = (f"TWIP model '{group.model}' ({_FLAVOUR_TEXT[group.flavour]}): generated NumPy "
                   "functions.")
            emit = emit_interval if language is INTERVAL else emit_python
            texts[rel] = emit(functions, python_banner(inputs), doc, constants)
        else:
            header, source = emit_c(group.c_prefix(language), functions, language, c_banner(inputs))
            texts[rel] = header if rel.endswith(".h") else source
    return texts


def generate(params: PhysicalParams, out_dir: Path = DEFAULT_OUT_DIR, models=MODEL_NAMES,
             flavours=FLAVOURS, report=print) -> list[str]:
    """Regenerate the stale groups into `out_dir`; returns the paths written.

    Parameters
    ----------
    params : PhysicalParams
        Values for the baked flavour (validated already).
    out_dir : Path
    models, flavours : sequence of str
    report : callable
        Receives one line per group: regenerated or up to date.
    """
    out_dir = Path(out_dir)
    pending: dict[str, str] = {}
    for group in all_groups(models, flavours):
        stale = stale_files(group, params, out_dir)
        label = f"{group.model}/{group.flavour}"
        if not stale:
            for rel in group.files():
                os.utime(out_dir / rel)
            report(f"up to date   {label}")
            continue
        pending.update(render(group, params))
        report(f"regenerated  {label} ({len(stale)} stale: {', '.join(sorted(stale))})")
    written = []
    for rel, text in pending.items():
        path = out_dir / rel
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            write_text(path, text)
            written.append(rel)
        else:
            os.utime(path)
    return written

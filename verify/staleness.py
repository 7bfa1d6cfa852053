"""Is generated/ what the generator makes from the current inputs, and from which parameter values?

`stale_generated_files` regenerates everything into a temporary folder and compares bytes (what CI
checks). `baked_value_mismatches` reads the values each baked file records in its banner and names
every one that differs from a parameter file, with the command that fixes it.
"""

from __future__ import annotations

import filecmp
import tempfile
from pathlib import Path

from ..codegen.banner import recorded_parameter_values
from ..codegen.generate import DEFAULT_OUT_DIR, all_groups, generate
from ..params import PhysicalParams


def stale_generated_files(params: PhysicalParams, committed: Path = DEFAULT_OUT_DIR) -> list[str]:
    """Files of `committed` that differ from a fresh generation (or are missing), relative paths.

    Regenerates everything into a temporary folder, so `committed` is never written.
    """
    with tempfile.TemporaryDirectory(prefix="twip-regen-") as tmp:
        generate(params, Path(tmp), report=lambda line: None)
        stale = []
        for group in all_groups():
            for rel in group.files():
                ours, theirs = Path(tmp) / rel, Path(committed) / rel
                if not theirs.exists() or not filecmp.cmp(ours, theirs, shallow=False):
                    stale.append(rel)
        return stale


def baked_value_mismatches(params: PhysicalParams, out_dir: Path = DEFAULT_OUT_DIR) -> list[str]:
    """One line per baked group of `out_dir` whose files do not all hold the values of `params`.

    Each line names the files, the values that differ (theirs and the parameter file's) and the
    command that rebakes them; empty when every baked file holds `params`' values.
    """
    lines = []
    fix = f"`twip generate --params {params.path} --out {out_dir}`"
    for group in all_groups(flavours=("baked", "firmware")):
        paths = [Path(out_dir) / rel for rel in group.files()]
        differing, unreadable = {}, []
        for path in paths:
            recorded = recorded_parameter_values(path)
            if recorded is None:
                unreadable.append(path.name)
                continue
            for name, value in params.values.items():
                if recorded.get(name) != value:
                    differing.setdefault(name, recorded.get(name))
        where = f"{Path(out_dir) / group.model}/ ({group.flavour})"
        if unreadable:
            lines.append(f"{where}: {', '.join(unreadable)} missing or without recorded values; run {fix}")
        if differing:
            values = "; ".join(f"{name} = {theirs!r} there, {params.values[name]!r} in {params.path.name}"
                               for name, theirs in differing.items())
            lines.append(f"{where}: baked from other values than {params.path}: {values}; run {fix}")
    return lines

"""Is generated/ what the generator makes from the current inputs? Regenerate and compare."""

from __future__ import annotations

import filecmp
import tempfile
from pathlib import Path

from twip.codegen import DEFAULT_OUT_DIR, all_groups, generate
from twip.params import PhysicalParams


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

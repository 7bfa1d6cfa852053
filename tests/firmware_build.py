"""The firmware built once per test session (``make`` with firmware/firmware.mk), for
tests/test_firmware.py and tests/test_pil.py, which share one xdist group and so one worker."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: What the tests need of ``make firmware`` (not the STM32 example, nor the float64 ELF).
TARGETS = ("mps2-an386/twip-example.elf", "twip-pil.elf", "host/twip-example", "host/twip-fuzz", "host/twip-fuzz-loop",
           "report.txt")
TOOLS = ("arm-none-eabi-gcc", "qemu-system-arm")


def missing_tools() -> list[str]:
    return [tool for tool in TOOLS if shutil.which(tool) is None]


def make(build: Path, *targets: str, **variables: str) -> subprocess.CompletedProcess:
    """``make`` in the checkout with the firmware's build folder in `build`. FW_GENERATED is an
    absolute path, so make takes the generated files as they are (no regeneration)."""
    assignments = {"PYTHON": sys.executable, "FW_BUILD": str(build), "FW_GENERATED": str(ROOT / "generated")}
    assignments |= variables
    # -j: the firmware group's worker holds the suite's longest path, so its build takes the other
    # cores too (make keeps the outputs the same whatever the job count)
    command = ["make", "-s", f"-j{os.cpu_count() or 1}", "-C", str(ROOT), *targets,
               *(f"{k}={v}" for k, v in assignments.items())]
    return subprocess.run(command, capture_output=True, text=True)


def build_firmware(tmp_path_factory) -> Path:
    """The session's firmware build folder (built on first use)."""
    if missing_tools():
        pytest.skip(f"no {', '.join(missing_tools())}")
    build = tmp_path_factory.getbasetemp() / "firmware"
    result = make(build, *(f"{build}/{target}" for target in TARGETS))
    if result.returncode != 0:
        pytest.fail(f"make firmware failed:\n{result.stdout}\n{result.stderr}")
    return build

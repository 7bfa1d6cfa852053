"""The optional CMake package of the firmware library (firmware/cmake/): built for the host and
installed, used by a project through find_package; and cross-built for the Cortex-M4F with the
toolchain file, which takes its flags from firmware/targets/cortex-m4f.mk."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CMAKE = ROOT / "firmware" / "cmake"

pytestmark = [pytest.mark.slow, pytest.mark.cc, pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake")]


def _cmake(*args: str) -> subprocess.CompletedProcess:
    result = subprocess.run(["cmake", *args], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def test_installed_package_links_into_a_users_project(tmp_path):
    _cmake("-S", str(CMAKE), "-B", str(tmp_path / "build"))
    _cmake("--build", str(tmp_path / "build"), "-j2")
    _cmake("--install", str(tmp_path / "build"), "--prefix", str(tmp_path / "prefix"))
    assert (tmp_path / "prefix" / "lib" / "cmake" / "twip" / "twipConfig.cmake").exists()
    assert (tmp_path / "prefix" / "include" / "twip" / "twip_derived_fw.h").exists()
    assert (tmp_path / "prefix" / "include" / "twip" / "twip_loop.h").exists()
    _cmake("-S", str(CMAKE / "example"), "-B", str(tmp_path / "example"), f"-DCMAKE_PREFIX_PATH={tmp_path / 'prefix'}")
    _cmake("--build", str(tmp_path / "example"))
    run = subprocess.run([str(tmp_path / "example" / "twip_cmake_example")], capture_output=True, text=True, check=True)
    # upright: the law runs (no fault); a NaN tilt: motors off with the non-finite-measurement flag
    assert run.stdout.splitlines() == ["step 0: finite 1 faults 0", "step 1: finite 1 faults 1"]


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="no arm-none-eabi-gcc")
def test_cross_build_is_for_the_cortex_m4f(tmp_path):
    _cmake("-S", str(CMAKE), "-B", str(tmp_path), f"-DCMAKE_TOOLCHAIN_FILE={CMAKE / 'cortex-m4f.cmake'}")
    _cmake("--build", str(tmp_path), "-j2")
    library = tmp_path / "libtwip_derived_fw.a"
    attributes = subprocess.run(["arm-none-eabi-readelf", "-A", str(library)], capture_output=True, text=True,
                                check=True).stdout
    assert "Tag_CPU_arch: v7E-M" in attributes and "Tag_FP_arch: VFPv4-D16" in attributes   # M4 with FPv4-SP
    assert "Tag_ABI_VFP_args: VFP registers" in attributes   # -mfloat-abi=hard
    symbols = subprocess.run(["arm-none-eabi-nm", str(library)], capture_output=True, text=True, check=True).stdout
    assert " T twip_ctrl_step" in symbols and " T twip_derived_fw_control_2s_b" in symbols
    assert " T twip_derived_fw_ekf" in symbols
    assert " T twip_loop_step" in symbols and " T twip_loop_init" in symbols   # the whole loop, frame to duties


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="no arm-none-eabi-gcc")
def test_the_example_cross_builds_and_links(tmp_path):
    """The user's project with the toolchain file: it links (newlib's system-call stubs, nosys.specs;
    before, _kill, _sbrk, _write, ... were undefined) into an ARM executable using the library."""
    toolchain = f"-DCMAKE_TOOLCHAIN_FILE={CMAKE / 'cortex-m4f.cmake'}"
    _cmake("-S", str(CMAKE), "-B", str(tmp_path / "build"), toolchain)
    _cmake("--build", str(tmp_path / "build"), "-j2")
    _cmake("--install", str(tmp_path / "build"), "--prefix", str(tmp_path / "prefix"))
    _cmake("-S", str(CMAKE / "example"), "-B", str(tmp_path / "example"), toolchain,
           f"-DCMAKE_PREFIX_PATH={tmp_path / 'prefix'}")
    _cmake("--build", str(tmp_path / "example"))
    elf = tmp_path / "example" / "twip_cmake_example"
    header = subprocess.run(["arm-none-eabi-readelf", "-h", str(elf)], capture_output=True, text=True,
                            check=True).stdout
    assert "Machine:" in header and "ARM" in header and "EXEC" in header
    symbols = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    assert " T twip_ctrl_step" in symbols and " T twip_derived_fw_control_2s_b_step" in symbols


def test_a_missing_generated_folder_is_named(tmp_path):
    """The wrong input: a model without generated firmware code stops the configuration, naming it."""
    result = subprocess.run(["cmake", "-S", str(CMAKE), "-B", str(tmp_path), "-DTWIP_MODEL=nonexistent"],
                            capture_output=True, text=True)
    assert result.returncode != 0 and "no generated firmware code in" in result.stderr

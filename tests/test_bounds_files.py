"""Reading a settings file is bounded: a FIFO, a device, a directory, a file over the size limit, TOML
nested past the parser's recursion and a huge value are each one line, without blocking or reading
without end, whichever reader gets them."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from twip.params import DEFAULT_PARAMS_PATH, ParamsError, load_params
from twip.params.control import DEFAULT_CONTROL_PATH, load_control
from twip.params.experiment import DEFAULT_EXPERIMENT_PATH, load_experiment
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH, load_scenarios
from twip.params.sensors import load_sensors
from twip.params.toml_files import MAX_FILE_BYTES

#: Every reader of a settings file, with its shipped file.
READERS = {"params": (load_params, DEFAULT_PARAMS_PATH), "control": (load_control, DEFAULT_CONTROL_PATH),
           "scenarios": (load_scenarios, DEFAULT_SCENARIOS_PATH), "sensors": (load_sensors, DEFAULT_SCENARIOS_PATH),
           "experiment": (load_experiment, DEFAULT_EXPERIMENT_PATH)}
#: The longest message a reader may give: a path, a dotted key, a range and a value cut to 60 characters.
LONGEST_MESSAGE = 400


def _one_line(load, path) -> str:
    with pytest.raises(ParamsError) as caught:
        load(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and "\n" not in message, message
    assert len(message) < LONGEST_MESSAGE + len(str(path)), message[:500]
    return message


@pytest.mark.parametrize("reader", list(READERS))
def test_a_fifo_is_refused_without_being_opened(tmp_path, reader):
    """A FIFO would block the reader until a writer came. A writer here waits for a reader to open
    the FIFO: a reader that opened it would get a settings file that ends, not the refusal."""
    load, shipped = READERS[reader]
    fifo = tmp_path / "settings.toml"
    os.mkfifo(fifo)

    def write():
        try:
            with open(fifo, "wb") as end:   # blocks until the FIFO is opened for reading
                end.write(shipped.read_bytes())
        except BrokenPipeError:             # opened only to let this writer go
            pass

    writer = threading.Thread(target=write, daemon=True)
    writer.start()
    try:
        assert "a FIFO, expected a regular file" in _one_line(load, fifo)
    finally:
        # lets the writer go, if no reader did: a read end held open (and drained) until the writer
        # is done, since the writer may not have reached its open() yet
        end = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
        try:
            while writer.is_alive():
                writer.join(0.05)
                try:
                    os.read(end, 1 << 16)
                except BlockingIOError:
                    pass
        finally:
            os.close(end)


@pytest.mark.parametrize("reader", list(READERS))
def test_a_directory_is_refused(tmp_path, reader):
    assert "a directory, expected a regular file" in _one_line(READERS[reader][0], tmp_path)


def test_an_endless_device_is_refused_before_a_read():
    """/dev/zero itself: read in a process whose address space is capped at 2 GB, so that a reader
    that read it would stop at a MemoryError (as it did) instead of taking the machine's memory."""
    code = ("import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
            "from twip.params import ParamsError, load_params\n"
            "try:\n    load_params('/dev/zero')\n"
            "except ParamsError as exc:\n    print(exc)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr[-2000:]
    assert result.stdout == "/dev/zero: cannot read parameter file: a character device, expected a regular file\n"


@pytest.mark.parametrize("reader", list(READERS))
def test_a_file_over_the_size_limit_is_refused(tmp_path, reader):
    load, shipped = READERS[reader]
    path = tmp_path / shipped.name
    path.write_bytes(shipped.read_bytes() + b"#" * MAX_FILE_BYTES + b"\n")
    assert f"expected at most {MAX_FILE_BYTES}" in _one_line(load, path)


@pytest.mark.parametrize("reader", list(READERS))
@pytest.mark.parametrize("opening, closing", [("[", "]"), ("{a = ", "}")], ids=["arrays", "inline tables"])
def test_toml_nested_past_the_parser_is_one_line(tmp_path, reader, opening, closing):
    """3000 levels: tomllib's recursion ends in RecursionError."""
    load, shipped = READERS[reader]
    path = tmp_path / shipped.name
    path.write_text(shipped.read_text() + f"\ndeep = {opening * 3000}1{closing * 3000}\n")
    line = len(shipped.read_text().splitlines()) + 2
    assert f"line {line}, key deep: not valid TOML: arrays or inline tables nested too deep" in _one_line(load, path)


@pytest.mark.parametrize("reader, key", [("params", "m = 2.0"), ("control", "rate_hz = 1000.0"),
                                         ("scenarios", "substeps = 1 "), ("sensors", "tag_height = 0.15"),
                                         ("experiment", "replicas = 3")])
def test_a_huge_value_is_cut_in_the_message(tmp_path, reader, key):
    """A 100 kB string as a number's value (a 50 MB one is over the size limit): the message shows its
    first characters."""
    load, shipped = READERS[reader]
    path = tmp_path / shipped.name
    text = shipped.read_text()
    assert key in text
    name = key.split("=")[0].strip()
    huge = "x" * 100_000
    path.write_text(text.replace(key, f'{name} = "{huge}" ', 1))
    message = _one_line(load, path)
    assert f"key '{name}'" in message or f".{name}'" in message
    assert "xxx..." in message

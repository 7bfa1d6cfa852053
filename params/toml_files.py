"""Reading a settings or parameter file: its bytes and its TOML table, or one line naming what is wrong."""

from __future__ import annotations

import json
import os
import re
import stat
import tomllib
from pathlib import Path


class ParamsError(ValueError):
    """A parameter file is missing, unreadable or holds an invalid entry."""


#: The largest settings file read [bytes]. The shipped ones are 1-10 kB and a campaign file of every
#: spread and combination is a few kB more; 1 MiB leaves a hundredfold margin while a file
#: read by mistake (a log, an image, a disk image) is refused before it is read.
MAX_FILE_BYTES = 1 << 20

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(name: str) -> str:
    """A key as messages write it: bare when TOML allows, else quoted with escapes, so it stays one line.

    Parameters
    ----------
    name : str
        One key of a TOML table.

    Returns
    -------
    str
    """
    return name if _BARE_KEY.fullmatch(name) else json.dumps(name)


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def read_bytes(path: Path, what: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file `path` of at most `limit` bytes; a one-line `ParamsError` otherwise.

    The file is checked with ``os.stat`` before it is opened, so a FIFO (which would block until a
    writer comes), a device (``/dev/zero`` reads without end) or a directory is refused without a
    read; at most ``limit + 1`` bytes are read, so a file that grows meanwhile is refused too.

    Parameters
    ----------
    path : Path
    what : str
        What the file is, for the message ("parameter file").
    limit : int
        The largest size accepted [bytes].

    Returns
    -------
    bytes
    """
    try:
        info = os.stat(path)
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read {what}: {exc.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ParamsError(f"{path}: cannot read {what}: {_file_kind(info.st_mode)}, expected a regular file")
    if info.st_size > limit:
        raise ParamsError(f"{path}: cannot read {what}: {info.st_size} bytes, expected at most {limit} "
                          f"(settings files are a few kB)")
    try:
        with open(path, "rb") as file:
            raw = file.read(limit + 1)
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read {what}: {exc.strerror}") from None
    if len(raw) > limit:
        raise ParamsError(f"{path}: cannot read {what}: more than {limit} bytes, expected at most {limit} "
                          f"(settings files are a few kB)")
    return raw


def read_toml(path: Path, what: str) -> tuple[bytes, dict]:
    """The bytes and the parsed table of a TOML file; a `ParamsError` naming the file otherwise.

    Parameters
    ----------
    path : Path
    what : str
        What the file is, for the message ("parameter file").

    Returns
    -------
    raw : bytes
    table : dict
    """
    raw = read_bytes(Path(path), what)
    try:
        return raw, tomllib.loads(raw.decode("utf-8"))
    except ValueError as exc:   # a decoding or TOML error, or an integer of more digits than Python converts
        raise ParamsError(f"{path}: not valid TOML: {_one_line(str(exc))}") from None
    except RecursionError:      # arrays or inline tables nested deeper than the parser's recursion
        line, key = _deepest_value(raw.decode("utf-8", errors="replace"))
        raise ParamsError(f"{path}: line {line}, key {key}: not valid TOML: arrays or inline tables nested too deep "
                          "for the parser, expected a few levels") from None


def _deepest_value(text: str) -> tuple[int, str]:
    """The line and the key of the most deeply nested value of a TOML `text` (for a file tomllib
    cannot parse): brackets and braces are counted outside strings and comments, and the key is the
    last ``name =`` at the depth of a table."""
    depth, deepest, found = 0, 0, (1, "?")
    key, quote = "?", None
    for number, line in enumerate(text.splitlines(), start=1):
        for i, char in enumerate(line):
            if quote:
                if char == quote and line[i - 1] != "\\":
                    quote = None
            elif char in "\"'":
                quote = char
            elif char == "#":
                break
            elif char in "[{":
                depth += 1
                if depth > deepest:
                    deepest, found = depth, (number, key)
            elif char in "]}":
                depth -= 1
            elif char == "=" and depth == 0:
                key = line[:i].strip() or "?"
    return found


def _one_line(text: str) -> str:
    """`text` on one line, cut to 200 characters (a decoding error quotes the bytes it met)."""
    text = " ".join(text.split())
    return text if len(text) <= 200 else text[:197] + "..."

"""A campaign's finished chunks on disk: Parquet shards, each with its sha256, read back only when intact.

`write_shard` writes a chunk's table as ``<out>/shards/<chunk key>.parquet``, then its checksum file
``<chunk key>.parquet.sha256`` (the sha256 of exactly the bytes written, in ``sha256sum``'s format:
``cd shards && sha256sum -c *.sha256`` checks them by hand), each atomically (`twip.atomic`).

`finished_rows` reads a shard only after its bytes have the recorded sha256, so a bit flip that still
parses (a changed KPI, a changed run key) is never used; then its rows must pass
`twip.campaigns.rows.check_row` and their run keys must hash to its name. A shard that fails any of
these, or has no checksum file (a crash between the two writes, or an older twip), is reported in one
line (which file, what is wrong), moved to ``shards/rejected/`` and its chunk run again. The
temporary files of an interrupted write (``.<name>.<random>.parquet``, ``.sha256``) are reported
and removed: the campaign holds the folder's lock (`twip.campaigns.folder_lock`), so no other
campaign is writing them.

Why a checksum file and not a digest inside the Parquet file: a file cannot hold the digest of its
own bytes, and a digest of the decoded rows stored in the metadata could only be checked after
decoding a possibly corrupted file (pyarrow crashes on some flips, and what it decodes from a
flipped page is its business). The cost is a second file, written second: a shard without one is
redone, never trusted.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Callable, Iterable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..atomic import atomic_path, write_text
from .rows import RowError, check_row

#: The shards' folder in a campaign's output folder, and where rejected shards go inside it.
SHARDS = "shards"
REJECTED = "rejected"
#: A checksum file's name is its shard's plus this.
CHECKSUM_SUFFIX = ".sha256"
#: The leftovers of `twip.atomic.atomic_path` (``.<stem>.<random><suffix>``) in the shards' folder.
TEMPORARY_SUFFIXES = (".parquet", CHECKSUM_SUFFIX)
_CHECKSUM_LINE = re.compile(r"([0-9a-f]{64})  (\S+)\n?")


class ShardError(ValueError):
    """A shard that may not be used: what is wrong with it."""


def chunk_key(keys: Iterable[str]) -> str:
    """Hash of a chunk's run keys, in order: its shard's name and its task's key."""
    return hashlib.sha256("\n".join(keys).encode()).hexdigest()[:20]


def checksum_path(shard: Path) -> Path:
    """The checksum file of `shard`."""
    return shard.with_name(shard.name + CHECKSUM_SUFFIX)


def write_shard(table: pa.Table, path: str | Path) -> Path:
    """`table` as the Parquet file `path`, then its checksum file (each written atomically); `path`."""
    path = Path(path)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    data = sink.getvalue().to_pybytes()
    with atomic_path(path) as temporary:
        temporary.write_bytes(data)
    write_text(checksum_path(path), f"{hashlib.sha256(data).hexdigest()}  {path.name}\n")
    return path


def read_shard(path: str | Path) -> list[dict]:
    """The rows of a shard written by `write_shard`, if its bytes and rows are intact.

    Raises
    ------
    ShardError
        Saying what is wrong: no checksum file, a sha256 that differs from the recorded one, a file
        pyarrow cannot read, a row that fails `check_row`, run keys that do not hash to its name.
    """
    path = Path(path)
    sidecar = checksum_path(path)
    if not sidecar.is_file():
        raise ShardError(f"no checksum file {sidecar.name} (a write cut short, or a shard of an older twip)")
    match = _CHECKSUM_LINE.fullmatch(sidecar.read_text(encoding="utf-8", errors="replace"))
    if match is None or match[2] != path.name:
        raise ShardError(f"its checksum file {sidecar.name} is not one line '<sha256>  {path.name}'")
    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    if digest != match[1]:
        raise ShardError(f"its sha256 is not the one {sidecar.name} recorded when it was written (changed or "
                         f"cut short since; now {len(data)} bytes)")
    try:
        rows = pq.read_table(pa.BufferReader(data)).to_pylist()
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise ShardError(f"not a Parquet table pyarrow can read ({str(exc).splitlines()[0]})") from None
    try:
        for row in rows:
            check_row(row)
    except RowError as exc:
        raise ShardError(f"a row fails its checks: {exc}") from None
    if chunk_key(row["run"] for row in rows) != path.stem:
        raise ShardError("its rows' run keys do not hash to its name")
    return rows


def finished_rows(out_dir: str | Path, keys: set[str], logs: bool = False,
                  say: Callable[[str], None] | None = None) -> dict[str, dict]:
    """Run key -> row of every run of `keys` in the intact shards of `out_dir` (with ``logs``, only
    those whose log is there too); every other shard and leftover temporary is said (`say`, one line
    each) and moved aside or removed (see the module docstring).
    """
    say = say if say is not None else (lambda line: None)
    folder = Path(out_dir) / SHARDS
    done: dict[str, dict] = {}
    for path in sorted(folder.iterdir()) if folder.is_dir() else []:
        if not path.is_file():
            continue
        if path.name.startswith("."):
            if path.suffix in TEMPORARY_SUFFIXES:
                say(f"{path}: a temporary file left by an interrupted write; removed")
                path.unlink(missing_ok=True)
            continue
        if path.suffix != ".parquet":
            continue
        try:
            rows = read_shard(path)
        except (ShardError, OSError) as exc:
            rejected = folder / REJECTED
            rejected.mkdir(exist_ok=True)
            for moved in (path, checksum_path(path)):
                if moved.exists():
                    os.replace(moved, rejected / moved.name)
            say(f"{path}: {exc}; moved into {SHARDS}/{REJECTED}/, its chunk will run again")
            continue
        for row in rows:
            if row["run"] in keys:
                done.setdefault(row["run"], row)
    if logs:
        done = {key: row for key, row in done.items() if (Path(out_dir) / "logs" / f"{key}.npz").exists()}
    return done

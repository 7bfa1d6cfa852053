"""Shards are used only when intact: bit flips, truncation, a missing or wrong checksum, rewritten rows and a
leftover temporary file are each reported in one line naming the file, and the chunk is run again, so the
table is the clean one.

One clean campaign (4 runs of 0.05 s in two shards, in process) is made per module; each test damages a
copy of its folder and runs the campaign again.
"""

from __future__ import annotations

import hashlib
import io
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign
from twip.campaigns.shards import REJECTED, SHARDS, checksum_path, write_shard
from twip.campaigns.table import same_rows

#: Simulated time of each run [s]: the shards' content matters here, not the runs.
SHORT = 0.05
#: One-bit flips per test, at positions drawn from this seed (a failure reproduces).
FLIPS, FLIP_SEED = 20, 2024
CAMPAIGN = f"""
[campaign]
seed = 11
count = 2
combinations = ["2S-B", "L-B"]
trajectories = ["circle"]
duration = {SHORT}
chunk = 2
[parameters]
m = {{ distribution = "uniform", low = -20, high = 20, unit = "%" }}
[initial]
theta = {{ distribution = "grid", low = 0.1, high = 1.0, unit = "value" }}
"""

pytestmark = pytest.mark.cc


@pytest.fixture(scope="module")
def clean(tmp_path_factory, host_build):
    """(campaign, engine, clean output folder, its result)."""
    folder = tmp_path_factory.mktemp("shards")
    (folder / "campaign.toml").write_text(CAMPAIGN)
    campaign = load_campaign(folder / "campaign.toml")
    engine = SimulationEngine("c", host_build)
    result = run_campaign(campaign, folder / "clean", engine, scheduler=SYNCHRONOUS, progress=None)
    assert result.executed == 4 and len(_shards(folder / "clean")) == 2
    return campaign, engine, folder / "clean", result


def _shards(out):
    return sorted((out / SHARDS).glob("*.parquet"))


def _copy(clean, tmp_path, name="out"):
    target = tmp_path / name
    shutil.copytree(clean[2], target)
    return target


def _rerun(clean, out):
    """Run the campaign again on `out`: (result, the lines it said besides progress)."""
    campaign, engine = clean[0], clean[1]
    stream = io.StringIO()
    result = run_campaign(campaign, out, engine, scheduler=SYNCHRONOUS, progress=stream)
    lines = [line for line in stream.getvalue().splitlines()
             if " runs (" not in line and "nothing to run" not in line and "finished before" not in line]
    return result, lines


def test_every_bit_flip_in_a_shard_is_reported_and_its_chunk_run_again(clean, tmp_path):
    """A flip that still parses (a KPI or a run key changed) used to be resumed from silently."""
    rng = np.random.default_rng(FLIP_SEED)
    shards = _shards(clean[2])
    for flip in range(FLIPS):
        out = _copy(clean, tmp_path, f"flip{flip}")
        shard = out / SHARDS / shards[flip % len(shards)].name
        data = bytearray(shard.read_bytes())
        at = int(rng.integers(len(data)))
        data[at] ^= 1 << int(rng.integers(8))
        shard.write_bytes(bytes(data))
        result, lines = _rerun(clean, out)
        assert len(lines) == 1 and lines[0].startswith(f"campaign {clean[0].name}: {shard}: its sha256 is not"), \
            (flip, at, lines)
        assert (result.executed, result.resumed) == (2, 2), (flip, at)
        assert same_rows(result.table, clean[3].table), (flip, at)
        assert (out / SHARDS / REJECTED / shard.name).exists() and shard.exists()   # kept aside, written anew


def _truncate(shard):
    shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])


def _drop_checksum(shard):
    checksum_path(shard).unlink()


def _garble_checksum(shard):
    checksum_path(shard).write_text("not a checksum\n")


def _rewrite(shard, change):
    """The shard rewritten by `write_shard` (so with a valid checksum) after `change(rows)`."""
    rows = pq.read_table(shard).to_pylist()
    change(rows)
    write_shard(pa.Table.from_pylist(rows), shard)


def _negative_overshoot(shard):
    _rewrite(shard, lambda rows: rows[0].update({"e_x.overshoot_pct": -5.0}))


def _rows_of_another_chunk(shard):
    other = next(path for path in _shards(shard.parent.parent) if path != shard)
    write_shard(pq.read_table(other), shard)


@pytest.mark.parametrize("damage, problem", [
    (_truncate, "its sha256 is not the one"),
    (_drop_checksum, "no checksum file"),
    (_garble_checksum, "checksum file"),
    (_negative_overshoot, "a row fails its checks: run "),
    (_rows_of_another_chunk, "its rows' run keys do not hash to its name"),
])
def test_a_damaged_or_unchecksummed_shard_is_reported_and_run_again(clean, tmp_path, damage, problem):
    out = _copy(clean, tmp_path)
    shard = _shards(out)[0]
    damage(shard)
    result, lines = _rerun(clean, out)
    assert len(lines) == 1 and lines[0].startswith(f"campaign {clean[0].name}: {shard}: ") and problem in lines[0]
    assert lines[0].endswith("its chunk will run again")
    assert (result.executed, result.resumed) == (2, 2)
    assert same_rows(result.table, clean[3].table)
    again, lines = _rerun(clean, out)   # the chunk written anew is intact
    assert (again.executed, again.resumed, lines) == (0, 4, [])


def test_a_temporary_file_of_an_interrupted_write_is_reported_removed_and_its_chunk_run_again(clean, tmp_path):
    """What atomic_path leaves when the process dies mid-write: .<name>.<random>.parquet, and no shard."""
    out = _copy(clean, tmp_path)
    shard = _shards(out)[0]
    temporary = shard.with_name(f".{shard.stem}.k2j3h4x_.parquet")
    temporary.write_bytes(shard.read_bytes()[:1000])
    shard.unlink()
    checksum_path(shard).unlink()
    result, lines = _rerun(clean, out)
    assert lines == [f"campaign {clean[0].name}: {temporary}: a temporary file left by an interrupted write; removed"]
    assert not temporary.exists() and (result.executed, result.resumed) == (2, 2)
    assert same_rows(result.table, clean[3].table)


def test_the_checksum_file_is_sha256sum_s_format(clean):
    for shard in _shards(clean[2]):
        digest, name = checksum_path(shard).read_text().split()
        assert name == shard.name and digest == hashlib.sha256(shard.read_bytes()).hexdigest()

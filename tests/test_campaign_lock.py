"""One campaign at a time in an output folder: a second `twip campaign` is refused with one line naming the
holder (pid, host, start time), and a holder killed with SIGKILL leaves no lock behind (the kernel drops it).

The holder is a real ``twip campaign`` in its own process, kept inside its campaign by a scheduler
without workers (a dask scheduler in this process: the campaign connects, takes the lock and waits for
a worker).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time

import distributed
import pytest

from tests.support import run_cli, user_environment
from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign
from twip.campaigns.errors import CampaignError
from twip.campaigns.folder_lock import LOCK_NAME, folder_lock

#: Seconds the holder may take to start (an interpreter, twip's imports, the campaign's sampling).
HOLDER_START = 60.0
CAMPAIGN = """
[campaign]
seed = 5
count = 2
combinations = ["2S-B"]
trajectories = ["circle"]
duration = 0.05
"""


def _holder_line(out, process, deadline):
    """The lock file's line once `process` has written it."""
    while time.monotonic() < deadline:
        path = out / LOCK_NAME
        text = path.read_text() if path.exists() else ""
        if text.endswith("\n"):
            return text
        assert process.poll() is None, process.communicate()
        time.sleep(0.1)
    raise AssertionError("the first campaign did not take the lock")


@pytest.mark.cc
def test_a_second_campaign_on_a_folder_is_refused_naming_the_holder_until_it_is_killed(tmp_path, host_build):
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN)
    out = tmp_path / "out"
    # no worker: the campaign connects, takes the lock and waits inside it for a worker
    empty = distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                                     dashboard_address=None, silence_logs=logging.ERROR)
    first = subprocess.Popen(
        [sys.executable, "-m", "twip", "campaign", str(path), "--out", str(out), "--build-dir", str(host_build),
         "--scheduler", empty.scheduler_address, "--no-workers-timeout", "120"],
        cwd=tmp_path, env=user_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = _holder_line(out, first, time.monotonic() + HOLDER_START)
        assert line.startswith(f"pid {first.pid} on {socket.gethostname()} since ") and str(path) in line
        second = run_cli("campaign", str(path), "--out", str(out), "--scheduler", "synchronous",
                         "--build-dir", str(host_build))
        assert second.returncode == 1 and second.stdout == ""
        assert second.stderr.count("\n") == 1 and second.stderr.startswith("twip: error: campaign campaign: ")
        assert "another campaign is running in this folder" in second.stderr and line.strip() in second.stderr
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]   # the second one wrote nothing
    finally:
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        empty.close()
    after = run_campaign(load_campaign(path), out, SimulationEngine("c", host_build), scheduler=SYNCHRONOUS,
                         progress=None)   # the killed holder's lock is gone (its line is still in the file)
    assert after.table.num_rows == 2 and (out / LOCK_NAME).read_text().startswith(f"pid {os.getpid()} ")


def test_the_lock_is_one_per_folder_and_released_at_the_end_of_the_block(tmp_path):
    with folder_lock(tmp_path / "a", "first"):
        with pytest.raises(CampaignError, match=f"pid {os.getpid()} on .* since .* \\(first\\)"):
            with folder_lock(tmp_path / "a"):
                pass
        with folder_lock(tmp_path / "b"):   # another folder is free
            pass
    with folder_lock(tmp_path / "a"):   # released
        pass

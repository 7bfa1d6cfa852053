"""The cluster lets in only who it should, and a campaign never hangs or prints a traceback on it.

- a mutual-TLS cluster (the README's openssl commands make the certificates; a scheduler and a worker of
  distributed's LocalCluster in this process, `security=`) runs a campaign to the same table as one in
  process, and refuses a client with another CA's certificate, one without a certificate and plain tcp;
- a bad address or bad credentials is one line and exit status 2 with nothing written; a scheduler that
  does not answer is one line within --connect-timeout; a cluster without a worker ends the campaign with
  one line after --no-workers-timeout;
- slow tier: ``dask scheduler`` and ``dask worker`` processes started with the README's TLS command lines,
  ``twip campaign --scheduler tls://...`` on them, and every worker killed mid-campaign.
"""

from __future__ import annotations

import io
import logging
import os
import re
import shlex
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.readme import README, blocks
from tests.support import run_cli, user_environment
from twip import cli
from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign
from twip.campaigns import cluster as campaign_cluster
from twip.campaigns.errors import CampaignError
from twip.campaigns.table import same_rows

distributed = pytest.importorskip("distributed")

CAMPAIGN = """
[campaign]
seed = 21
count = 2
combinations = ["2S-B", "L-B"]
trajectories = ["circle"]
duration = 0.05
chunk = 1
[parameters]
m = { distribution = "uniform", low = -20, high = 20, unit = "%" }
"""
#: Seconds given to a refusal or a time-out before the test calls it a hang: the stated timeout plus
#: this slack. A hang guard, not a speed target: without the time-outs under test these calls never
#: return, and a loaded machine may take many seconds to start and stop a client.
SLACK = 60.0
#: The README's certificate block: its openssl lines, run as they are.
OPENSSL = [line for body in blocks("text") if "openssl req -x509" in body for line in body.splitlines() if line]
#: The README's TLS cluster lines (dask scheduler, dask worker, twip campaign).
TLS_LINES = next(body for body in blocks("text") if "--protocol tls" in body).splitlines()


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    """The README's CA, node and user certificates, and a rogue CA with a user of its own (``rogue/``)."""
    if shutil.which("openssl") is None:
        pytest.skip("needs the openssl command")
    folder = tmp_path_factory.mktemp("tls")
    (folder / "rogue").mkdir()
    for where in (folder, folder / "rogue"):
        for line in OPENSSL:
            subprocess.run(line, shell=True, cwd=where, check=True, capture_output=True)
    return folder


def _node_security(folder: Path):
    """The scheduler's and the worker's credentials: the node certificate in each role."""
    node = {"cert": str(folder / "node.pem"), "key": str(folder / "node.key")}
    return distributed.Security(tls_ca_file=str(folder / "ca.pem"), require_encryption=True,
                                **{f"tls_{role}_{kind}": node[kind] for role in ("scheduler", "worker", "client")
                                   for kind in ("cert", "key")})


def _user(folder: Path) -> list[str]:
    return ["--tls-ca-file", str(folder / "ca.pem"), "--tls-cert", str(folder / "user.pem"),
            "--tls-key", str(folder / "user.key")]


@pytest.fixture
def campaign_file(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN)
    return path


def test_the_readme_shows_the_tls_commands_this_module_runs():
    assert len(OPENSSL) == 6 and OPENSSL[0].startswith("openssl req -x509")
    assert [line.split()[:2] for line in TLS_LINES] == [["dask", "scheduler"], ["dask", "worker"], ["twip", "campaign"]]
    assert "Plain `tcp://` has no authentication" in " ".join(README.split())


def test_the_parser_s_timeouts_are_the_cluster_module_s():
    assert cli.DEFAULT_CONNECT_TIMEOUT == campaign_cluster.DEFAULT_CONNECT_TIMEOUT
    assert cli.DEFAULT_NO_WORKERS_TIMEOUT == campaign_cluster.DEFAULT_NO_WORKERS_TIMEOUT


@pytest.mark.parametrize("options, expected", [
    (["--scheduler", "foo://bar"], "--scheduler 'foo://bar': expected tcp://HOST:PORT or tls://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1"], "with a port number"),
    (["--scheduler", "tls://127.0.0.1:8786"], "a tls:// scheduler needs this client's credentials, --tls-ca-file"),
    (["--scheduler", "tls://127.0.0.1:8786", "--tls-cert", "{tls}/user.pem"], "expected all three"),
    (["--scheduler", "tcp://127.0.0.1:8786", *_user(Path("{tls}"))], "the TLS options need a tls:// address"),
    ([*_user(Path("{tls}"))], "only with a --scheduler tls://HOST:PORT"),
    (["--scheduler", "tls://127.0.0.1:8786", "--tls-ca-file", "{tls}/ca.pem", "--tls-cert", "{tls}/user.pem",
      "--tls-key", "{tls}/node.key"], "expected a PEM certificate and its private key"),
    (["--scheduler", "tls://127.0.0.1:8786", "--tls-ca-file", "{tls}/missing.pem", "--tls-cert", "{tls}/user.pem",
      "--tls-key", "{tls}/user.key"], "missing.pem': no such file"),
    (["--connect-timeout", "0"], "--connect-timeout: expected a number of seconds > 0, got 0.0"),
    (["--no-workers-timeout", "nan"], "--no-workers-timeout: expected a number of seconds > 0, got nan"),
])
def test_a_bad_address_or_bad_credentials_is_one_line_and_nothing_is_written(certificates, campaign_file,
                                                                            tmp_path, options, expected):
    out = tmp_path / "out"
    options = [option.replace("{tls}", str(certificates)) for option in options]
    result = run_cli("campaign", str(campaign_file), "--out", str(out), *options)
    assert result.returncode == 2 and result.stdout == "" and not out.exists()
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("twip: error: ") and expected in result.stderr


def _silent_port():
    """A socket that listens and never answers: a scheduler that does not respond."""
    silent = socket.create_server(("127.0.0.1", 0))
    silent.listen(8)
    return silent, silent.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_one_line_within_the_connect_timeout(campaign_file, tmp_path):
    silent, port = _silent_port()
    start = time.monotonic()
    with silent:
        result = run_cli("campaign", str(campaign_file), "--out", str(tmp_path / "out"),
                         "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1")
    assert time.monotonic() - start < 1 + SLACK
    # bad input: one line and exit 2 before the campaign says anything or makes its folder
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and not (tmp_path / "out").exists()
    assert result.stderr.startswith(f"twip: error: --scheduler: could not connect to the scheduler at "
                                    f"tcp://127.0.0.1:{port} within 1 s")


@pytest.mark.cc
def test_a_tls_cluster_runs_the_campaign_and_refuses_who_has_no_certificate_of_its_ca(certificates, campaign_file,
                                                                                   host_build, tmp_path):
    campaign, engine = load_campaign(campaign_file), SimulationEngine("c", host_build)
    alone = run_campaign(campaign, tmp_path / "alone", engine, scheduler=SYNCHRONOUS, progress=None)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://",
                                  host="127.0.0.1", security=_node_security(certificates), dashboard_address=None,
                                  silence_logs=logging.ERROR) as tls_cluster:
        address = tls_cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        user = campaign_cluster.tls_security(*(certificates / name for name in ("ca.pem", "user.pem", "user.key")))
        spread = run_campaign(campaign, tmp_path / "tls", engine, scheduler=address, security=user, progress=None)
        assert spread.executed == 4 and same_rows(alone.table, spread.table)

        rogue = certificates / "rogue"
        refusals = {
            "another CA": ["--scheduler", address, "--tls-ca-file", str(rogue / "ca.pem"),
                           "--tls-cert", str(rogue / "user.pem"), "--tls-key", str(rogue / "user.key")],
            "another CA's certificate": ["--scheduler", address, "--tls-ca-file", str(certificates / "ca.pem"),
                                         "--tls-cert", str(rogue / "user.pem"), "--tls-key", str(rogue / "user.key")],
            "plain tcp": ["--scheduler", address.replace("tls://", "tcp://")],
        }
        for who, options in refusals.items():
            start = time.monotonic()
            result = run_cli("campaign", str(campaign_file), "--out", str(tmp_path / "rogue"), *options,
                             "--connect-timeout", "2")
            assert time.monotonic() - start < 2 + SLACK, who
            assert result.returncode == 2 and result.stderr.count("\n") == 1 and result.stderr.startswith(
                f"twip: error: --scheduler: could not connect to the scheduler at {options[1]}"), (who, result)

        host, port = address.removeprefix("tls://").rsplit(":", 1)
        context = ssl.create_default_context(cafile=str(certificates / "ca.pem"))
        context.check_hostname = False   # dask's certificates name no host; the CA is what counts
        with socket.create_connection((host, int(port)), timeout=5) as raw:
            try:
                with context.wrap_socket(raw) as tls:   # no client certificate
                    received = tls.recv(1024)
            except (ssl.SSLError, ConnectionError):
                received = b""
        assert received == b"", "the scheduler talked to a client without a certificate"


def test_a_cluster_without_a_worker_ends_the_campaign_with_one_line(campaign_file, tmp_path):
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.ERROR) as empty:
        start = time.monotonic()
        result = run_cli("campaign", str(campaign_file), "--out", str(tmp_path / "out"),
                         "--scheduler", empty.scheduler_address, "--no-workers-timeout", "1")
    assert time.monotonic() - start < 1 + SLACK
    assert result.returncode == 1 and "no worker is connected to the scheduler; waiting up to 1 s" in result.stderr
    assert result.stderr.splitlines()[-1] == ("twip: error: campaign campaign: no worker was connected to the "
                                              "scheduler for 1 s (every worker ended, or none was started); the "
                                              "finished chunks are kept, run again to resume")


def _free_port() -> int:
    with socket.create_server(("127.0.0.1", 0)) as probe:
        return probe.getsockname()[1]


def _readme_line(index: int, folder: Path, port: int) -> list[str]:
    """One of the README's TLS lines for this machine: HOST is 127.0.0.1, the port a free one, one worker
    process, dask's certificates those of `folder`."""
    line = TLS_LINES[index].split("#")[0].replace("HOST", "127.0.0.1").replace("8786", str(port))
    line = line.replace("--nworkers 8", "--nworkers 1")
    words = shlex.split(line)
    return [str(folder / word) if word.endswith((".pem", ".key")) else word for word in words]


class _KillOnFirstChunk(io.StringIO):
    """A progress stream that kills the worker processes (their session) at the first finished chunk."""

    def __init__(self, session: int):
        super().__init__()
        self.session, self.killed = session, False

    def write(self, text):
        if not self.killed and re.search(r"\d+/\d+ runs \(", text):
            os.killpg(self.session, signal.SIGKILL)
            self.killed = True
        return super().write(text)


@pytest.mark.slow
@pytest.mark.cc
def test_dask_processes_started_as_the_readme_says_run_a_tls_campaign_and_their_death_ends_the_next(
        certificates, campaign_file, host_build, tmp_path):
    port = _free_port()
    dask = [str(Path(sys.executable).with_name("dask"))]
    scheduler_cmd = dask + _readme_line(0, certificates, port)[1:] + ["--host", "127.0.0.1"]
    worker_cmd = dask + _readme_line(1, certificates, port)[1:]
    twip = _readme_line(2, certificates, port)
    env = user_environment()
    scheduler = subprocess.Popen(scheduler_cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True)
    worker = subprocess.Popen(worker_cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        address = f"tls://127.0.0.1:{port}"
        out = tmp_path / "out"
        result = run_cli("campaign", str(campaign_file), *twip[3:], "--out", str(out), "--build-dir", str(host_build),
                         "--connect-timeout", "60")
        assert result.returncode == 0, result.stderr
        assert twip[3:5] == ["--scheduler", address]
        alone = run_campaign(load_campaign(campaign_file), tmp_path / "alone", SimulationEngine("c", host_build),
                             scheduler=SYNCHRONOUS, progress=None)
        assert same_rows(alone.table, pq.read_table(out / "runs.parquet"))

        bigger = tmp_path / "bigger.toml"
        bigger.write_text(CAMPAIGN.replace("count = 2", "count = 40"))
        stream = _KillOnFirstChunk(worker.pid)
        security = campaign_cluster.tls_security(*(certificates / name for name in ("ca.pem", "user.pem",
                                                                                     "user.key")))
        start = time.monotonic()
        with pytest.raises(CampaignError, match="no worker was connected to the scheduler for 2 s"):
            run_campaign(load_campaign(bigger), tmp_path / "bigger", SimulationEngine("c", host_build),
                         scheduler=address, security=security, no_workers_timeout=2, progress=stream)
        assert stream.killed and time.monotonic() - start < 60
        assert "no worker is connected to the scheduler" in stream.getvalue()
        assert list((tmp_path / "bigger" / "shards").glob("*.sha256"))   # what finished is kept
    finally:
        for process in (worker, scheduler):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


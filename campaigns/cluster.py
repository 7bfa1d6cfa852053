"""The dask cluster of a campaign: the scheduler's address, mutual TLS, and a client that does not wait for ever.

A scheduler address is ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (`check_address`). Plain tcp has
no authentication: whoever reaches the port can run code on the workers and, through dask's
pickled messages, in the campaign's process. It is for localhost or a network every user of which
is trusted. Across machines use tls: `tls_security` makes the `distributed.Security` of a CA file, a
certificate and its key (``twip campaign --tls-ca-file --tls-cert --tls-key``), or dask's own
configuration gives them (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``); the
scheduler and the workers started with certificates of the same CA accept only clients with one.

`connect` gives up after a stated time with one line (`CampaignError`), not a traceback after
dask's 30 s. `WatchedClient` is the client as `twip.simulation.batch.map_tasks` uses it, with a
thread that asks the scheduler for its workers every second: when none is connected (every worker
died, or none was started) it says so once, and after `no_workers_timeout` seconds without one it
cancels the campaign's tasks, so that the campaign ends with a line instead of waiting for ever.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import math
import ssl
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from ..params import ParamsError
from .errors import CampaignError

#: The schemes a campaign connects with.
SCHEMES = ("tcp", "tls")
#: Seconds to wait for the scheduler to answer (dask's own default is 30 s).
DEFAULT_CONNECT_TIMEOUT = 10.0
#: Seconds a campaign waits with no worker connected before it stops.
DEFAULT_NO_WORKERS_TIMEOUT = 60.0
#: Seconds between two questions to the scheduler (at most; a shorter timeout polls more often).
POLL_SECONDS = 1.0
#: dask's configuration keys of the client's TLS credentials.
DASK_TLS_KEYS = {"ca_file": "distributed.comm.tls.ca-file", "cert": "distributed.comm.tls.client.cert",
                 "key": "distributed.comm.tls.client.key"}


def check_address(address: str) -> str:
    """The scheme (``"tcp"`` or ``"tls"``) of a scheduler address ``SCHEME://HOST:PORT``.

    Raises
    ------
    ParamsError
        For another scheme, or no host and port.
    """
    scheme, separator, rest = str(address).partition("://")
    expected = "expected tcp://HOST:PORT or tls://HOST:PORT, or 'synchronous' (no cluster)"
    if not separator or scheme not in SCHEMES:
        raise ParamsError(f"--scheduler {address!r}: {expected}")
    host, colon, port = rest.rpartition(":")
    if not (host and colon and port.isdigit() and 0 < int(port) < 65536):
        raise ParamsError(f"--scheduler {address!r}: {expected}, with a port number")
    return scheme


def check_timeout(option: str, seconds: float) -> float:
    """`seconds` if it is a finite number > 0; ParamsError naming `option` otherwise."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ParamsError(f"{option}: expected a number of seconds > 0, got {seconds!r}")
    return float(seconds)


def tls_security(ca_file: str | Path, cert: str | Path, key: str | Path):
    """The `distributed.Security` of mutual TLS with these PEM files (encryption required).

    Parameters
    ----------
    ca_file : path
        The cluster's CA certificate: the scheduler's and workers' certificates must be signed by it.
    cert, key : path
        This client's certificate (signed by the same CA) and its private key.

    Raises
    ------
    ParamsError
        Naming the option of a missing or unreadable file, or a certificate and key that do not load
        together.
    """
    from distributed import Security

    files = {"--tls-ca-file": ca_file, "--tls-cert": cert, "--tls-key": key}
    for option, path in files.items():
        if not Path(path).is_file():
            raise ParamsError(f"{option} {str(path)!r}: no such file (expected a PEM file)")
    try:
        context = ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(ca_file))
    except (ssl.SSLError, OSError) as exc:
        raise ParamsError(f"--tls-ca-file {str(ca_file)!r}: not a PEM CA certificate ({exc})") from None
    try:
        context.load_cert_chain(str(cert), str(key))
    except (ssl.SSLError, OSError) as exc:
        raise ParamsError(f"--tls-cert {str(cert)!r}, --tls-key {str(key)!r}: expected a PEM certificate and "
                          f"its private key ({exc})") from None
    return Security(tls_ca_file=str(ca_file), tls_client_cert=str(cert), tls_client_key=str(key),
                    require_encryption=True)


def security_for(address: str, security=None):
    """The `distributed.Security` to connect to `address` with: `security`, or for a tls:// address
    without one the credentials of dask's configuration (None for tcp://).

    Raises
    ------
    ParamsError
        For a tls:// address without credentials, or credentials with a tcp:// address.
    """
    scheme = check_address(address)
    if scheme == "tcp":
        if security is not None and security.require_encryption:
            raise ParamsError(f"--scheduler {address!r}: the TLS options need a tls:// address")
        return security
    if security is not None:
        return security
    import dask

    configured = {name: dask.config.get(key, None) for name, key in DASK_TLS_KEYS.items()}
    if all(configured.values()):
        return tls_security(**configured)
    raise ParamsError(f"--scheduler {address!r}: a tls:// scheduler needs this client's credentials, "
                      "--tls-ca-file, --tls-cert and --tls-key (or in dask's configuration "
                      "distributed.comm.tls.ca-file, .client.cert and .client.key)")


@contextlib.contextmanager
def connect(address: str, security, timeout: float) -> Iterator:
    """A `distributed.Client` of the scheduler at `address`, closed after the block.

    The scheduler is first asked for dask's handshake under a deadline of `timeout` seconds, in a
    thread of its own (a peer that accepts the connection and never answers holds a Client's start
    for ever, whatever its timeout).

    Raises
    ------
    CampaignError
        When the scheduler does not answer, or refuses the credentials, within `timeout` seconds.
    """
    from distributed import Client

    try:
        with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="twip-campaign-connect") as pool:
            pool.submit(asyncio.run, _handshake(address, security, timeout)).result()
        client = Client(address, security=security, timeout=timeout)
    except Exception as exc:   # OSError (dask's CommClosedError, a time-out), or whatever a peer that is not
        # a dask scheduler makes dask raise (a MemoryError: an HTTP server's reply read as a frame length)
        reason = (str(exc).splitlines() or [""])[0][:200] or "no answer"
        hint = (" (are the CA, certificate and key the cluster's?)" if address.startswith("tls://") else
                "" if isinstance(exc, OSError) else " (is it a dask scheduler?)")
        raise CampaignError(f"could not connect to the scheduler at {address} within {timeout:g} s: "
                            f"{reason}{hint}") from None
    with client:
        yield client


async def _handshake(address: str, security, timeout: float) -> None:
    """Open and close one connection to `address` (dask's handshake included) within `timeout` seconds."""
    from distributed import Security
    from distributed.comm import connect as open_comm

    arguments = (security or Security()).get_connection_args("client")
    comm = await asyncio.wait_for(open_comm(address, timeout=timeout, **arguments), timeout)
    await comm.close()


class WatchedClient:
    """A client as `map_tasks` uses it (``submit``, ``scheduler_info``), stopped when no worker is left.

    Used as a context manager: a thread asks the scheduler for its workers every `POLL_SECONDS` (or
    a fifth of `timeout`, if less). When there is none, it says so once; after `timeout` seconds
    without one it cancels every task submitted through this object (so that dask's ``wait``
    returns) and records why in `reason`, for the campaign to raise.

    Parameters
    ----------
    client : distributed.Client
    timeout : float
        Seconds without a connected worker after which the tasks are cancelled.
    say : callable
        Where the lines go.
    """

    def __init__(self, client, timeout: float, say: Callable[[str], None]):
        self.client, self.timeout, self.say = client, timeout, say
        self.futures: list = []
        self.reason: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="twip-campaign-watchdog", daemon=True)

    def submit(self, *args, **kwargs):
        """``client.submit``, the future remembered."""
        future = self.client.submit(*args, **kwargs)
        self.futures.append(future)
        return future

    def __getattr__(self, name):
        return getattr(self.client, name)

    def __enter__(self) -> WatchedClient:
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self._stop.set()
        self._thread.join()

    def _workers(self) -> int:
        try:
            return len(self.client.nthreads())
        except Exception:   # a scheduler that does not answer has no worker for us
            return 0

    def _watch(self) -> None:
        poll = min(POLL_SECONDS, self.timeout / 5)
        since = None
        while not self._stop.wait(poll):
            workers = self._workers()
            if workers:
                if since is not None:
                    self.say(f"{workers} worker{'s' if workers > 1 else ''} connected again")
                since = None
            elif since is None:
                since = time.monotonic()
                self.say(f"no worker is connected to the scheduler; waiting up to {self.timeout:g} s for one")
            elif time.monotonic() - since >= self.timeout:
                self.reason = (f"no worker was connected to the scheduler for {self.timeout:g} s (every worker "
                               "ended, or none was started); the finished chunks are kept, run again to resume")
                self.client.cancel([future for future in self.futures if not future.done()], force=True)
                return

"""One campaign at a time in an output folder: an exclusive lock that says who holds it.

`folder_lock` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``<out>/.campaign.lock`` and holds it for the
whole campaign; the holder writes its process id, host, start time and campaign into the file. A
second campaign on the same folder is refused at once with a `CampaignError` naming the holder
(rather than waiting: it would only redo or wait for the same runs, and a user who started it by
mistake wants to know). The kernel releases the lock when the holding process ends, killed or not,
so a stale lock file (its text is the last holder's) never blocks.

The file is written in place and never replaced or removed: a lock on a file that another process
renamed over or deleted would be a lock on a different inode. flock works between processes of one
machine on a local disk and, on Linux, over NFS (where the kernel maps it to a POSIX lock); on other
shared file systems check it before relying on it.
"""

from __future__ import annotations

import datetime
import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import CampaignError

#: The lock file in the output folder.
LOCK_NAME = ".campaign.lock"
#: At most this many bytes of a holder's line are shown.
_HOLDER_BYTES = 512


@contextmanager
def folder_lock(out: str | Path, what: str = "") -> Iterator[Path]:
    """Hold the campaign lock of folder `out` (made if missing) for the block; yields the lock file.

    Parameters
    ----------
    out : path
        The campaign's output folder.
    what : str
        Said in the lock file after the holder (the campaign's name and file).

    Raises
    ------
    CampaignError
        When another process holds it: the message names that process (pid, host, start time).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, _HOLDER_BYTES, 0).decode("utf-8", errors="replace").strip()
            raise CampaignError(f"{out}: another campaign is running in this folder, "
                                f"{holder or 'a process that has not yet written its name'} (lock {path}); "
                                "wait for it to end or give another --out") from None
        started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        line = f"pid {os.getpid()} on {socket.gethostname()} since {started}{f' ({what})' if what else ''}\n"
        os.ftruncate(fd, 0)
        os.pwrite(fd, line.encode(), 0)
        yield path
    finally:
        os.close(fd)   # releases the lock

"""Writing outputs so that a failure never leaves a half-written file behind.

Every writer of the project (generated code, caches, reports, run logs, figures) goes through
`atomic_path`: the content is written to a temporary file beside the target, which is renamed over
the target only when writing succeeded.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | Path, mode: int = 0o644) -> Iterator[Path]:
    """A temporary path beside `path` to write to; renamed over `path` when the block succeeds.

    The temporary file keeps the target's suffix (``np.savez`` and ``savefig`` go by it). On any
    exception it is removed and the target is left as it was.

    Examples
    --------
    >>> with atomic_path(folder / "figure.png") as temporary:   # doctest: +SKIP
    ...     figure.savefig(temporary)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str, mode: int = 0o644) -> Path:
    """Write `text` (UTF-8, ``\\n`` line ends) to `path` atomically; returns `path`."""
    with atomic_path(path, mode) as temporary:
        temporary.write_text(text, encoding="utf-8", newline="\n")
    return Path(path)

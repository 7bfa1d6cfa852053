"""What this user's own runs wrote, told apart from what a folder they were handed holds.

Two artefacts of the build run code when they are loaded: the derivation's cache (a pickle) and the
compiled libraries (loaded with ctypes). Both are signed when written, with an HMAC-SHA256 under a
key kept outside the project, in the user's own configuration folder (`key_path`, made on first
use, readable by the user alone), and checked before they are loaded. A crafted or foreign file,
whatever its name, fails the check before anything of it runs, and is rebuilt.

The key is never in the checkout, a build folder, a shard or anything a user hands on, so a copied
build folder is rebuilt on another account: that is the point.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
from pathlib import Path

#: Bytes of a new key.
KEY_BYTES = 32
#: The suffix of a file's signature beside it.
SIGNATURE_SUFFIX = ".sig"


class SigningKeyError(RuntimeError):
    """The signing key cannot be read or made safely (its file is readable by others, or no regular file)."""


def key_path() -> Path:
    """``$TWIP_KEY_FILE``, else ``$XDG_CONFIG_HOME/twip/signing.key``, else ``~/.config/twip/signing.key``."""
    if os.environ.get("TWIP_KEY_FILE"):
        return Path(os.environ["TWIP_KEY_FILE"])
    config = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return config / "twip" / "signing.key"


_KEYS: dict[str, bytes] = {}


def key() -> bytes:
    """This user's signing key, made (0600, in a 0700 folder) on first use.

    Raises
    ------
    SigningKeyError
        When the key file is not a regular file, is readable or writable by others, or is too short.
    """
    path = key_path()
    if str(path) in _KEYS:
        return _KEYS[str(path)]
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    try:
        handle = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        pass
    else:
        with os.fdopen(handle, "wb") as stream:
            stream.write(secrets.token_bytes(KEY_BYTES))
    info = os.stat(path, follow_symlinks=False)
    if not stat.S_ISREG(info.st_mode):
        raise SigningKeyError(f"{path}: the signing key is not a regular file")
    if info.st_mode & 0o077:
        raise SigningKeyError(f"{path}: the signing key is readable or writable by others (mode "
                              f"{stat.S_IMODE(info.st_mode):o}); expected 600")
    value = path.read_bytes()
    if len(value) < KEY_BYTES:
        raise SigningKeyError(f"{path}: the signing key holds {len(value)} bytes, expected {KEY_BYTES}")
    _KEYS[str(path)] = value
    return value


def signature(data: bytes) -> str:
    """The hex HMAC-SHA256 of `data` under this user's key."""
    return hmac.new(key(), data, hashlib.sha256).hexdigest()


def is_signed(data: bytes, recorded: str | None) -> bool:
    """Whether `recorded` is this user's signature of `data` (compared in constant time)."""
    return recorded is not None and hmac.compare_digest(signature(data), recorded.strip())


def signature_path(path: Path) -> Path:
    """Where the signature of `path` is kept: beside it, ``<name>.sig``."""
    return Path(path).with_name(Path(path).name + SIGNATURE_SUFFIX)


def write_signature(path: Path) -> Path:
    """Sign the file at `path` (its bytes as they are now); returns the signature's path."""
    target = signature_path(path)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    temporary.write_text(signature(Path(path).read_bytes()) + "\n")
    temporary.replace(target)
    return target


#: Largest file `signed_bytes` reads: the derivation's pickles are tens of KB, a library a few MB.
MAX_SIGNED_BYTES = 64 * 2**20


def signed_bytes(path: Path, max_bytes: int = MAX_SIGNED_BYTES) -> bytes | None:
    """The bytes of the file at `path` when this user's signature beside it matches them, else None
    (no file, not a regular file, larger than `max_bytes`, no signature, or another's). Nothing but a
    regular file of bounded size is read."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode) or info.st_size > max_bytes:
            return None
        recorded = signature_path(path).read_text()[:200]
        with open(path, "rb") as stream:
            data = stream.read(max_bytes + 1)
    except (OSError, UnicodeDecodeError):
        return None
    return data if len(data) <= max_bytes and is_signed(data, recorded) else None

"""Compile generated C into a shared library on the host (gcc), with the warnings it must pass.

Used by the C backend of the simulator and by the checks of generated code in `twip.verify`.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ...signing import signature_path, signed_bytes, write_signature

#: Warnings every generated file must compile cleanly under.
C_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC")
#: Added for float32 files: any float -> double promotion or double -> float narrowing is an error.
C_FLAGS_FLOAT32 = ("-Wdouble-promotion", "-Wfloat-conversion")


class CompileError(RuntimeError):
    """gcc rejected a generated file; the message holds its stderr."""


def compiler() -> str:
    """The host C compiler: gcc, else cc; CompileError when there is neither."""
    found = shutil.which("gcc") or shutil.which("cc")
    if not found:
        raise CompileError("no C compiler (gcc or cc) on PATH")
    return found


def compile_shared(source: Path, out_dir: Path, single: bool, defines: tuple[str, ...] = (),
                   include_dirs: tuple[Path, ...] = (), depends: tuple[Path, ...] = ()) -> Path:
    """Compile one C file into ``<out_dir>/lib<stem>-<digest>.so``, or reuse it.

    The digest covers the source, its header, the files it `depends` on (e.g. generated files it
    includes), the compiler and the flags, so a library in `out_dir` is compiled once per content
    and reused by every later call (tests, summary, runs). A library is reused only when this
    user's own build signed it (`twip.signing`): its name is predictable, so a library of that name
    in a folder a user was handed is refused with one line and compiled again, never loaded.

    Parameters
    ----------
    source : Path
        A generated ``.c`` file (its header beside it).
    out_dir : Path
        Folder of the library; created if needed.
    single : bool
        float32 code: adds `C_FLAGS_FLOAT32`.
    defines, include_dirs : optional
        ``-D`` definitions (``NAME=value``) and ``-I`` folders.
    depends : optional
        Further files whose content the library depends on.

    Raises
    ------
    CompileError
        With the command and gcc's stderr.
    """
    source, out_dir = Path(source).resolve(), Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    flags = (C_FLAGS + (C_FLAGS_FLOAT32 if single else ()) + tuple(f"-D{d}" for d in defines)
             + tuple(f"-I{Path(d).resolve()}" for d in include_dirs))
    digest = hashlib.sha256("\0".join((compiler(), *flags)).encode())
    for path in (source, source.with_suffix(".h"), *map(Path, depends)):
        digest.update(path.read_bytes() if path.exists() else b"")
    library = out_dir / f"lib{source.stem}-{digest.hexdigest()[:16]}.so"
    if signed_bytes(library) is not None:
        return library
    # One process compiles a library; the others (test workers, a study's processes) wait for it.
    with open(out_dir / f".{library.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if signed_bytes(library) is not None:
            return library
        if library.exists():   # a name anyone can predict: refused unless this user's build signed it
            print(f"twip: {library}: not built by this user's compile (no signature of ours); refusing it and "
                  "compiling again", file=sys.stderr, flush=True)
        temporary = out_dir / f".{library.name}.{os.getpid()}.tmp"
        command = [compiler(), *flags, "-shared", "-o", str(temporary), str(source), "-lm"]
        result = subprocess.run(command, capture_output=True, text=True, cwd=source.parent)
        if result.returncode != 0:
            temporary.unlink(missing_ok=True)
            raise CompileError(f"{source}: {' '.join(command)}\n{result.stderr}")
        signature_path(library).unlink(missing_ok=True)
        temporary.replace(library)
        write_signature(library)
    return library

"""Nothing in a folder a user is handed runs code: the derivation's cache and the compiled libraries
are loaded only when this user's own run signed them (twip.signing)."""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys

import pytest

from twip import signing


class _Payload:
    """What a crafted cache file does when unpickled: write a marker file (a stand-in for os.system)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture
def own_key(tmp_path, monkeypatch):
    """A signing key of this test's own (the user's real key is left alone)."""
    monkeypatch.setenv("TWIP_KEY_FILE", str(tmp_path / "config" / "signing.key"))
    monkeypatch.setattr(signing, "_KEYS", {})
    return signing.key_path()


def test_the_key_is_made_private_and_a_shared_key_is_refused(own_key):
    signing.key()
    assert oct(own_key.stat().st_mode & 0o777) == "0o600" and len(own_key.read_bytes()) == signing.KEY_BYTES
    signing._KEYS.clear()
    own_key.chmod(0o644)
    with pytest.raises(signing.SigningKeyError, match="readable or writable by others"):
        signing.key()


def test_a_signature_holds_for_its_bytes_only(own_key, tmp_path):
    path = tmp_path / "artefact.bin"
    path.write_bytes(b"the bytes")
    signing.write_signature(path)
    assert signing.signed_bytes(path) == b"the bytes"
    path.write_bytes(b"the bytez")
    assert signing.signed_bytes(path) is None
    path.write_bytes(b"the bytes")
    signing.signature_path(path).write_text("0" * 64 + "\n")
    assert signing.signed_bytes(path) is None
    os.mkfifo(tmp_path / "fifo")
    assert signing.signed_bytes(tmp_path / "fifo") is None   # never opened: a FIFO would block


def test_a_crafted_derivation_cache_never_runs(own_key, tmp_path):
    """A cache pickle whose unpickling runs a command (as a crafted build/derivation/ file would):
    `twip derive` refuses it in one line before it is loaded, derives again and signs its own."""
    cache = tmp_path / "cache"
    cache.mkdir()
    marker = tmp_path / "ran"
    for stage in ("dynamics", "laws"):
        (cache / f"paper-{stage}.pickle").write_bytes(pickle.dumps(_Payload(marker)))
    env = dict(os.environ, TWIP_CACHE_DIR=str(cache), TWIP_KEY_FILE=str(own_key))
    result = subprocess.run([sys.executable, "-m", "twip", "derive", "--model", "paper"], capture_output=True,
                            text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert not marker.exists()
    refusals = [line for line in result.stderr.splitlines() if "not written by this user's derivation" in line]
    assert len(refusals) == 2 and all(line.startswith("twip: ") for line in refusals)
    assert signing.signed_bytes(cache / "paper-laws.pickle") is not None
    again = subprocess.run([sys.executable, "-m", "twip", "derive", "--model", "paper"], capture_output=True,
                           text=True, env=env)
    assert "up to date" in again.stdout and "refusing" not in again.stderr


@pytest.mark.cc
def test_a_crafted_library_of_the_predicted_name_is_never_loaded(own_key, tmp_path, capsys):
    """A shared library with a constructor, placed under the name compile_shared would give the
    real one: it is refused in one line and compiled again, and its constructor never runs."""
    from twip.simulation.loop.host_build import compile_shared

    source = tmp_path / "law.c"
    source.write_text("double twip_law(double x) { return 2.0 * x; }\n")
    build = tmp_path / "build"
    library = compile_shared(source, build, single=False)
    marker = tmp_path / "ran"
    crafted = tmp_path / "crafted.c"
    crafted.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void) '
                       f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n'
                       "double twip_law(double x) { return -x; }\n")
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(library), str(crafted)], check=True)
    shutil.copy(library, tmp_path / "keep.so")
    again = compile_shared(source, build, single=False)
    assert again == library and not marker.exists()
    assert "not built by this user's compile" in capsys.readouterr().err
    import ctypes

    law = ctypes.CDLL(str(again)).twip_law
    law.restype, law.argtypes = ctypes.c_double, [ctypes.c_double]
    assert law(1.5) == 3.0 and not marker.exists()

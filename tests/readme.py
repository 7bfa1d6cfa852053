"""The examples of README.md, read from the README itself: code blocks by language, and the shell
commands of its ```sh blocks in order."""

from __future__ import annotations

import re

from tests.support import ROOT

README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)
#: The suite itself: CI runs it, through .ci/run.
TEST_COMMAND = "make test"


def blocks(language: str) -> list[str]:
    return [body for lang, body in BLOCKS if lang == language]


def commands() -> list[str]:
    lines = (line.split("#")[0].strip() for body in blocks("sh") for line in body.splitlines())
    return [line for line in lines if line]

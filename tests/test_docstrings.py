"""Docstrings against signatures, in the style of python-control's ``docstrings_test.py``.

Every public function and class of every module of the package has a docstring; where a docstring
has a numpydoc ``Parameters`` section, it documents each parameter of the signature, and no
parameter the signature lacks (a renamed argument leaves a stale entry behind). One-line docstrings
of small helpers are allowed: they name no parameters to go stale.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import twip

#: Modules not imported here: the generated code (checked against its own spec), and the emulator's,
#: which needs unicorn (tested where it runs).
SKIPPED = ("twip.generated", "twip.__main__")


def _modules():
    names = ["twip"]
    for info in pkgutil.walk_packages(twip.__path__, "twip."):
        if not info.name.startswith(SKIPPED) and ".tests" not in info.name and ".bench" not in info.name:
            names.append(info.name)
    return sorted(names)


MODULES = [name for name in _modules() if not name.startswith(("twip.tests", "twip.bench", "twip.build"))]


def _public(module):
    for name, value in vars(module).items():
        if name.startswith("_") or getattr(value, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(value) or inspect.isclass(value):
            yield name, value
            if inspect.isclass(value):
                for member, function in vars(value).items():
                    if inspect.isfunction(function) and not member.startswith("_"):
                        yield f"{name}.{member}", function


_SECTION = re.compile(r"^\s*Parameters\n\s*-{3,}\n(.*?)(?=^\s*\n\s*[A-Z][A-Za-z ]+\n\s*-{3,}|\Z)", re.M | re.S)
_ENTRY = re.compile(r"^\s{0,8}(\*{0,2}[A-Za-z_][A-Za-z_0-9]*(?:\s*,\s*\*{0,2}[A-Za-z_][A-Za-z_0-9]*)*)\s*(?::|$)", re.M)


def documented_parameters(doc: str) -> set[str] | None:
    """The names a numpydoc Parameters section documents (``x, y : float`` counts both), or None."""
    match = _SECTION.search(doc)
    if match is None:
        return None
    names = set()
    indent = None
    for line in match.group(1).splitlines():
        if not line.strip():
            continue
        depth = len(line) - len(line.lstrip())
        indent = depth if indent is None else indent
        if depth == indent:
            entry = _ENTRY.match(line)
            if entry:
                names.update(part.strip().lstrip("*") for part in entry.group(1).split(","))
    return names


def problems(qualified: str, value) -> list[str]:
    doc = inspect.getdoc(value)
    if not doc:
        return [f"{qualified}: no docstring"]
    function = value.__init__ if inspect.isclass(value) else value
    if inspect.isclass(value) and "Parameters" not in doc:
        return []
    documented = documented_parameters(doc)
    if documented is None:
        return []
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return []
    actual = {name for name, p in signature.parameters.items() if name not in ("self", "cls")
              and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
    out = [f"{qualified}: parameter '{name}' not documented" for name in sorted(actual - documented)]
    stale = documented - actual - {"args", "kwargs", "**kwargs"}
    if not any(p.kind == p.VAR_KEYWORD for p in signature.parameters.values()):
        out += [f"{qualified}: documents '{name}', which it does not take" for name in sorted(stale)]
    return out


@pytest.mark.parametrize("name", MODULES)
def test_public_docstrings_match_their_signatures(name):
    module = importlib.import_module(name)
    assert inspect.getdoc(module), f"{name}: no module docstring"
    found = [line for qualified, value in _public(module) for line in problems(f"{name}.{qualified}", value)]
    assert not found, "\n".join(found)


def test_the_check_catches_a_stale_and_a_missing_parameter():
    """A docstring that names a renamed argument, or omits one, fails; a matching one passes."""
    def stale(a, b):
        """Stale.

        Parameters
        ----------
        a : float
        c : float
        """

    def matching(a, b=1, *, c=None):
        """Matching.

        Parameters
        ----------
        a, b : float
        c : str, optional
        """

    assert problems("stale", stale) == ["stale: parameter 'b' not documented",
                                        "stale: documents 'c', which it does not take"]
    assert problems("matching", matching) == []
    assert problems("bare", lambda x: x) == ["bare: no docstring"]

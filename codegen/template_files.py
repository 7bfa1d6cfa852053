"""Template files of the generated code's skeletons (string.Template syntax)."""

from pathlib import Path

TEMPLATE_DIR = Path(__file__).resolve().parent / "templates"


def load_template(name: str) -> str:
    """The text of template `name` of ``codegen/templates``."""
    return (TEMPLATE_DIR / name).read_text()

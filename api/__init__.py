"""twip: from the TWIP vehicle's Lagrangian to verified generated C and Python.

Public API: `load_plant`. The pipeline's stages are the subpackages `twip.params`,
`twip.derivation`, `twip.codegen`, `twip.generated` and `twip.verify`; the console script is `twip`.
"""

from .plant import Plant, load_plant

__all__ = ["Plant", "load_plant"]
__version__ = "0.1.0"

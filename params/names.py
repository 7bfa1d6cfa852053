"""The physical parameters' names, in the order of the generated code's parameter vector ``p``.

Kept apart from the loader: the derivation depends on these names and their order only, not on how
a parameter file is read.
"""

#: Table 1 of the paper, in the order of the run-time parameter vector `p` of the generated code.
PARAMETER_NAMES: tuple[str, ...] = ("g", "M_W", "m", "r", "l", "J_W", "J_theta", "J_delta", "D")

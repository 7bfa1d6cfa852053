"""Checking: the generated code against its equations, and the paper's stability conditions against
the vehicle (`twip verify`): the linearization with python-control, the Lyapunov conditions and
theorems along runs of the generated C, the region of attraction, the paper-diff report and the
main job's summary."""

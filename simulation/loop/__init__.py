"""The closed loop and where its code runs: `Run`, `simulate`, the backends, the whole run in C,
the host build of the generated C and the failure criteria."""

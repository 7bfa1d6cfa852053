"""Proofs (beyond the paper): certificates that `twip verify` re-checks without re-solving.

Modules
-------
model
    The forward subsystem at rest as exact rational polynomials, from twip's symbolic f, g and the
    settings files (`Inputs`: what a certificate is for); the actuator's pieces.
lie, rigorous, flow
    Lie derivatives of the held-input flow (its Taylor series in the period), arb bounds of functions
    of theta, per theta-cell polynomial approximations of the one-period map with rigorous errors.
problem, newton, sos, certify
    The target polynomial of each cell, Newton-polytope bases, the SDP (cvxpy + Clarabel), the level
    search, exact rounding: the SOS certificate (needs the solver).
exact, check
    The independent re-check of a certificate file (no SDP solver): exact identities, LDL'.
falsify
    A trajectory search for the smallest level at which V does not fall over one period.
lyapunov
    V = z' P z of the sampled certificate (the same V, so the levels compare).
"""

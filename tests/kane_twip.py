"""An independent second derivation of the TWIP dynamics: Kane's method (sympy.physics.mechanics).

Built from the same physical assumptions as `twip.derivation.twip_mechanics` (rigid body, wheels
as masses with axle inertia J_W only, rolling without slip) but not from its code: frames, points,
partial velocities and the constraint elimination are sympy.physics.mechanics'. The independent
generalized speeds are the paper's z = [omega, v, theta_dot], so Kane's equations for them are
eq. (3) row by row, with no freedom of scaling.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
import sympy.physics.mechanics as me

from twip.derivation.symbols import J_W, M_W, D, J_delta, J_theta, g, l, m, r


@dataclass(frozen=True)
class KaneModel:
    mass_matrix: sp.Matrix      # coefficient of z_dot in Kane's equations for z (eq. 3's M_bar)
    remainder: sp.Matrix        # the rest: B_bar tau - G_bar - V_bar z
    speeds: tuple               # (omega, v, theta_dot) as dynamicsymbols
    angles: tuple               # (delta, theta) as dynamicsymbols
    torques: tuple              # (tau_l, tau_r)


def kane_model() -> KaneModel:
    x, y, delta, theta, th_l, th_r = me.dynamicsymbols("x y delta theta theta_l theta_r")
    u_omega, u_v, u_theta, u_lat, u_l, u_r = me.dynamicsymbols("u_omega u_v u_theta u_lat u_l u_r")
    tau_l, tau_r = sp.symbols("tau_l tau_r", real=True)

    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", (delta, N.z))          # heading frame, A.y along the axle
    B = A.orientnew("B", "Axis", (theta, A.y))          # body, tilted about the axle
    WL = A.orientnew("WL", "Axis", (th_l, A.y))
    WR = A.orientnew("WR", "Axis", (th_r, A.y))
    A.set_ang_vel(N, u_omega * N.z)
    B.set_ang_vel(A, u_theta * A.y)
    WL.set_ang_vel(A, u_l * A.y)
    WR.set_ang_vel(A, u_r * A.y)

    O = me.Point("O")
    O.set_vel(N, 0)
    C = O.locatenew("C", x * N.x + y * N.y + r * N.z)  # axle centre
    C.set_vel(N, u_v * A.x + u_lat * A.y)
    G = C.locatenew("G", l * B.z)
    G.v2pt_theory(C, N, B)
    CL = C.locatenew("CL", D / 2 * A.y)
    CR = C.locatenew("CR", -D / 2 * A.y)
    CL.v2pt_theory(C, N, A)
    CR.v2pt_theory(C, N, A)
    PL = CL.locatenew("PL", -r * A.z)                   # contact points
    PR = CR.locatenew("PR", -r * A.z)
    PL.v2pt_theory(CL, N, WL)
    PR.v2pt_theory(CR, N, WR)

    kinematics = [
        x.diff() - (u_v * sp.cos(delta) - u_lat * sp.sin(delta)),
        y.diff() - (u_v * sp.sin(delta) + u_lat * sp.cos(delta)),
        delta.diff() - u_omega, theta.diff() - u_theta, th_l.diff() - u_l, th_r.diff() - u_r,
    ]
    no_slip = [PL.vel(N).dot(A.x), PR.vel(N).dot(A.x), PL.vel(N).dot(A.y)]

    body = me.RigidBody("body", G, B, m, (me.inertia(B, J_delta, J_theta, J_delta), G))
    wheel_l = me.RigidBody("wheel_l", CL, WL, M_W, (me.inertia(WL, 0, J_W, 0), CL))
    wheel_r = me.RigidBody("wheel_r", CR, WR, M_W, (me.inertia(WR, 0, J_W, 0), CR))
    loads = [
        (G, -m * g * N.z), (CL, -M_W * g * N.z), (CR, -M_W * g * N.z),
        (WL, tau_l * A.y), (WR, tau_r * A.y), (B, -(tau_l + tau_r) * A.y),  # motors: wheel vs body
    ]
    kane = me.KanesMethod(N, q_ind=[x, y, delta, theta, th_l, th_r], u_ind=[u_omega, u_v, u_theta],
                          kd_eqs=kinematics, u_dependent=[u_lat, u_l, u_r], velocity_constraints=no_slip)
    fr, frstar = kane.kanes_equations([body, wheel_l, wheel_r], loads)
    dependent = sp.solve(no_slip, [u_lat, u_l, u_r], dict=True)[0]
    dependent_rates = {u.diff(): value.diff(me.dynamicsymbols._t) for u, value in dependent.items()}
    equations = (fr + frstar).subs(dependent_rates).subs(dependent).doit()
    rates = [u.diff() for u in (u_omega, u_v, u_theta)]
    mass = -equations.jacobian(rates)
    remainder = equations.subs({rate: 0 for rate in rates})
    return KaneModel(mass, remainder,   # as derived: the tests compare them by an exact zero test
                     (u_omega, u_v, u_theta), (delta, theta), (tau_l, tau_r))

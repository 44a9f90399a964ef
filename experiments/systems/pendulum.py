"""A planar pendulum: a point mass held on a circle by an equality constraint (SPEC 8 example).

q = [x, y], the mass's position relative to the pivot at the origin. Nothing holds the mass but
the constraint g = x^2 + y^2 == length^2, stabilized as g'' + 2 zeta omega g' + omega^2 (g -
length^2) = 0: the control force is the rod's tension, derived by CasADi. Gravity -m g in y is the
applied force. Every number is a parameter, so one FMU serves every mass, length and gain.
"""

import casadi as ca

from gplc_sym import Constraint, System


def build() -> System:
    s = System("pendulum", 2)
    m = s.parameter("m", 1.0)            # kg
    gravity = s.parameter("g", 9.81)     # m/s^2
    length = s.parameter("length", 1.0)  # m
    omega = s.parameter("omega", 10.0)   # rad/s, the constraint oscillator's natural frequency
    zeta = s.parameter("zeta", 1.0)      # damping ratio (1: critically damped, no overshoot)
    s.mass_matrix = m * ca.SX.eye(2)
    s.forces = ca.vertcat(0, -m * gravity)
    s.add(Constraint(ca.sumsqr(s.q), "==", length ** 2, omega=omega, zeta=zeta, name="length"))
    return s

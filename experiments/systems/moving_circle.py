"""A point mass kept inside a circle whose centre moves: a time-dependent inequality (SPEC 8).

q = [x, y]. The circle of radius R has its centre at c(t) = (amplitude sin(frequency t),
lift t^2 / 2): it swings sideways and accelerates upwards. The constraint |q - c(t)|^2 <= R^2
is active only while the mass is outside; then g'' + 2 zeta omega g' + omega^2 (g - R^2) = 0
pulls it back, with the dg/dt terms of the moving centre derived by CasADi. Gravity -m g in y is
the applied force. This is the README's "constraint of your own", with its numbers as defaults.
"""

import casadi as ca

from gplc_sym import Constraint, System


def centre(s: System, amplitude, frequency, lift) -> ca.SX:
    return ca.vertcat(amplitude * ca.sin(frequency * s.t), 0.5 * lift * s.t ** 2)


def build() -> System:
    s = System("moving_circle", 2)
    R = s.parameter("R", 3.0)                  # m
    m = s.parameter("m", 2.0)                  # kg
    gravity = s.parameter("g", 9.81)           # m/s^2
    amplitude = s.parameter("amplitude", 1.0)  # m, sideways swing of the centre
    frequency = s.parameter("frequency", 2.0)  # rad/s
    lift = s.parameter("lift", 1.0)            # m/s^2, upward acceleration of the centre
    omega = s.parameter("omega", 3.0)          # rad/s
    zeta = s.parameter("zeta", 0.7)
    s.mass_matrix = m * ca.SX.eye(2)
    s.forces = ca.vertcat(0, -m * gravity)
    inside = ca.sumsqr(s.q - centre(s, amplitude, frequency, lift))
    s.add(Constraint(inside, "<=", R ** 2, omega=omega, zeta=zeta, name="inside"))
    return s

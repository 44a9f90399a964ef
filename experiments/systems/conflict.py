"""Constraints that cannot all hold: a leader-follower pair on a road (SPEC 8, SPEC 1 conflicts).

q = [x_leader, x_follower], positions along a line. Three constraints:
- "leader": the leader drives at a prescribed speed, x_leader - speed t == 0 (equality; the
  time goes into g, not into the threshold c, which the stabilization takes as a constant);
- "gap": the follower is asked to stay `gap` behind the leader, x_leader - x_follower == gap
  (equality);
- "safety": it may never come closer than `safe` (> gap), safe - (x_leader - x_follower) <= 0
  (inequality).
Once the follower is closer than `safe`, "gap" and "safety" have parallel rows (A = [1, -1] and
[-1, 1]) with right sides that disagree: the KKT matrix is singular and no acceleration obeys
both. The step is then the Udwadia-Kalaba least-squares compromise (SPEC 1, eq. 9): the gap
accelerates by the mean of what the two rows ask, so it settles at (gap + safe) / 2 when their
omega and zeta are the same, and the step says it `regularized`. Linear drag on both cars is
the applied force.
"""

import casadi as ca

from gplc_sym import Constraint, System


def build() -> System:
    s = System("convoy", 2)
    m_leader = s.parameter("m_leader", 2.0)      # kg
    m_follower = s.parameter("m_follower", 1.0)  # kg
    drag = s.parameter("drag", 0.5)              # N s/m, on both cars
    speed = s.parameter("speed", 2.0)            # m/s, the leader's prescribed speed
    gap = s.parameter("gap", 1.0)                # m, asked of the follower
    safe = s.parameter("safe", 2.0)              # m, the least distance allowed
    omega = s.parameter("omega", 4.0)            # rad/s, every row
    zeta = s.parameter("zeta", 1.0)
    x_leader, x_follower = s.q[0], s.q[1]
    s.mass_matrix = ca.diag(ca.vertcat(m_leader, m_follower))
    s.forces = -drag * s.qd
    distance = x_leader - x_follower
    s.add(Constraint(x_leader - speed * s.t, "==", 0.0, omega=omega, zeta=zeta, name="leader"),
          Constraint(distance, "==", gap, omega=omega, zeta=zeta, name="gap"),
          Constraint(safe - distance, "<=", 0.0, omega=omega, zeta=zeta, name="safety"))
    return s

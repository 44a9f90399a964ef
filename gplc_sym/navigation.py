"""Navigation as applied force (SPEC 7): targets, virtual leaders and deadlock resolution.

Navigation is force, safety is constraint. A target pulls its agent through the applied force
f of the System, so the KKT step still enforces the active collision rows exactly: the
navigation law is the unconstrained motion those rows correct. Everything here is symbolic
(CasADi SX), so it is derived, generated into C and latched in model exchange like the rest
of the law: the saturation, the leader's segments and the right-hand turn are relations too.

Target of agent i: a timed path of knots (t_k, x_k, y_k), strictly increasing in t. A goal is
the path of one knot; shorter paths are padded with knots that stay at the last point, so one
symbolic structure of L knots serves every agent (and one FMU every scenario of that shape).
    p_T(t), v_T(t): before t_0 the first point, v_T = 0; on [t_k, t_k+1) linear, v_T the
    segment's velocity (at a knot, the next segment's); from t_(L-1) on the last point, v_T = 0.
    v_pref = v_T + sat(e / relax_time, max_speed),  e = p_T - p,  sat(x, V) = x min(1, V/|x|)
    f_nav = m (v_pref - v) / relax_time
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca

DEADLOCK_RESOLUTIONS = ("none", "right-hand", "right-hand-clear")
RIGHT_HAND_ANGLE = 75.0
"""Default largest turn of the preferred velocity [degrees] (`right_hand_angle`). Below 90, so a
fully turned agent still closes on its target (at cos 75 = 0.26 of its speed): a spiral in,
never an orbit. Chosen by experiments/navigation/deadlock_study.md (README, navigation)."""
RIGHT_HAND_RANGE = 13.0
"""Default reach of the right-hand rule in units of the agent's larger buffer extent (11.7 m for
the 0.9 m buffers of the circle swaps): far enough that a head-on pair at 1.5 m/s each turns
early enough to pass with its buffers apart (README, navigation)."""
CLEARANCE_MARGIN = 4.0 / 3.0
"""Default clearance margin (`clearance_margin`) in units of the agent's larger buffer extent:
with 0.9 m buffers the push starts 1.2 m before the buffers touch, at 3 m between centres."""
CLEARANCE_GAIN = 2.0
"""Default `clearance_gain` [1/s]: the speed at which the preferred velocity backs out of the
clearance zone per metre inside it. Chosen on the N = 256 and 1024 circle swaps (README,
benchmark): 1 lets squeezes through at N = 1024, 4 holds the crowd apart so that few arrive."""


def saturate(x: ca.SX, limit: ca.SX) -> ca.SX:
    """sat(x, V) = x min(1, V / |x|), and sat(0, V) = 0 (if_else never lets V / 0 through)."""
    norm = ca.norm_2(x)
    return x * ca.if_else(norm > limit, limit / norm, 1)


def path_state(knots: ca.SX, t: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(p_T, v_T) of a piecewise-linear timed path; knots is L x 3 (t, x, y)."""
    n = knots.shape[0]
    point = lambda k: knots[k, 1:].T
    p, v = point(0), ca.SX.zeros(2)  # before t_0: wait at the first point
    for k in range(n - 1):
        t0, t1 = knots[k, 0], knots[k + 1, 0]
        on = ca.logic_and(t >= t0, t < t1)
        velocity = (point(k + 1) - point(k)) / (t1 - t0)
        p = ca.if_else(on, point(k) + (t - t0) * velocity, p)
        v = ca.if_else(on, velocity, v)
    after = t >= knots[n - 1, 0]
    return ca.if_else(after, point(n - 1), p), ca.if_else(after, ca.SX.zeros(2), v)


def preferred_velocity(p: ca.SX, t: ca.SX, knots: ca.SX, max_speed: ca.SX, relax_time: ca.SX) -> ca.SX:
    p_target, v_target = path_state(knots, t)
    return v_target + saturate((p_target - p) / relax_time, max_speed)


def right_hand_turn(v_pref: ca.SX, p: ca.SX, others: Sequence[ca.SX], angle: ca.SX, reach: ca.SX,
                    target: ca.SX | None = None, clearance: ca.SX | float = 1.0,
                    velocities: Sequence[ca.SX] | None = None) -> ca.SX:
    """Turn v_pref clockwise by up to `angle` (radians) while the agent closes in on other agents
    standing close ahead of it, between it and its target.

    Other agent j at offset d = p_j - p (velocity v_j) weighs
        w_j = (1 - |d| / reach)+  clip(d . (v_pref - v_j) / (|d| |v_pref|), 0, 1)  b_j,
        b_j = clip((|p_T - p| + l - |d|) / l, 0, 1),   l = `clearance`:
    full weight touching and straight ahead while j stands still (then the middle factor is the
    cosine of the angle between d and v_pref), none beside, behind or beyond `reach`, none for an
    agent that moves away as fast as this one wants to follow it (a column in a corridor), and
    none for agents farther than the target (plus l): an agent that has arrived is not turned
    away from its goal by its neighbours at theirs. Without `velocities` the others count as
    standing still; without `target`, b_j = 1. The turn is -angle * min(1, sum w_j): every agent
    turns the same way, so head-on pairs pass right-to-right and a symmetric crowd circulates (a
    roundabout) instead of pressing together. Only the direction of the preferred velocity
    changes, never the rows.
    """
    remaining = None if target is None else ca.norm_2(target - p)
    velocities = velocities if velocities is not None else [ca.SX.zeros(2)] * len(others)
    weight, speed = ca.SX(0), ca.norm_2(v_pref)
    for q, v_other in zip(others, velocities):
        weight += right_hand_weight(v_pref, p, q, v_other, reach, remaining, clearance, speed)
    return turned(v_pref, angle, weight)


def right_hand_weight(v_pref: ca.SX, p: ca.SX, q: ca.SX, v_other: ca.SX, reach: ca.SX,
                      remaining: ca.SX | None = None, clearance: ca.SX | float = 1.0,
                      speed: ca.SX | None = None) -> ca.SX:
    """w_j of right_hand_turn for the other agent at q moving with v_other (0 beyond `reach`), so
    a crowd's sum needs only the agents within reach; remaining = |p_T - p| (None: b_j = 1).
    speed = |v_pref| (None: computed here): a crowd computes it, and remaining, once per agent
    rather than once per pair, with the same arithmetic."""
    speed = ca.norm_2(v_pref) if speed is None else speed
    d = q - p
    distance = ca.norm_2(d)
    closing = ca.dot(d, v_pref - v_other) / ca.if_else(distance * speed > 0, distance * speed, 1)
    w = ca.fmax(0, 1 - distance / reach) * ca.fmin(1, ca.fmax(0, closing))
    if remaining is not None:
        w *= ca.fmin(1, ca.fmax(0, (remaining + clearance - distance) / clearance))
    return w


def turned(v_pref: ca.SX, angle: ca.SX, weight: ca.SX) -> ca.SX:
    """v_pref turned clockwise by angle * min(1, weight): right_hand_turn from its summed weight."""
    turn = -angle * ca.fmin(1, weight)  # negative: clockwise, to the right
    c, s = ca.cos(turn), ca.sin(turn)
    return ca.vertcat(c * v_pref[0] - s * v_pref[1], s * v_pref[0] + c * v_pref[1])


def clearance_push(v_pref: ca.SX, p: ca.SX, q: ca.SX, v_other: ca.SX, inner: ca.SX, margin: ca.SX,
                   gain: ca.SX) -> ca.SX:
    """What "right-hand-clear" takes off the agent's preferred velocity for the other agent at q
    (velocity v_other), so that it does not press into its neighbours:

        depth = inner + margin - |d|,  d = q - p,  n = d / |d|  (0 for |d| = 0),
        push = clip(depth / margin, 0, 1) max(0, n . (v_pref - v_other) + gain depth) n,

    inner = the sum of both agents' larger buffer extents (their buffers touch there). Inside the
    clearance zone the preferred velocity may not close in on the other agent, and must back away
    from it at `gain` times the depth; the clip fades the push in over the margin, so it is
    continuous. Why: the decentralized law's squeeze. A robot whose buffer is pressed from two
    nearly opposite sides gets two nearly opposite active rows, and their exact solution is a
    sideways acceleration that grows as the rows align (README, benchmark); navigation that never
    presses keeps crowds out of that configuration. Zero beyond inner + margin, so a crowd's sum
    needs only the agents within that distance.
    """
    d = q - p
    distance = ca.norm_2(d)
    n = d / ca.if_else(distance > 0, distance, 1)
    depth = inner + margin - distance
    closing = ca.dot(n, v_pref - v_other) + gain * depth
    return ca.fmin(1, ca.fmax(0, depth / margin)) * ca.fmax(0, closing) * n


def kept_clear(v_pref: ca.SX, push: ca.SX, max_speed: ca.SX) -> ca.SX:
    """v_pref less the summed clearance_push, no faster than max_speed or v_pref itself: pushes
    from several sides never make an agent rush.

    The cap is x min(1, limit / |x|) (limit > 0; |x| = 0 gives 0), written with fmin rather
    than saturate's comparison: an agent cruising at max_speed without a push sits exactly on
    the cap, and a comparison there would be an event indicator at zero that a model-exchange
    solver stops at again and again (200 times slower on the 8-robot swap)."""
    x = v_pref - push
    return x * ca.fmin(1, ca.fmax(max_speed, ca.norm_2(v_pref)) / ca.norm_2(x))


def navigation_force(mass: ca.SX, v: ca.SX, v_pref: ca.SX, relax_time: ca.SX, has_target: ca.SX) -> ca.SX:
    """f_nav = m (v_pref - v) / relax_time for an agent with a target, else 0."""
    return ca.if_else(has_target > 0.5, mass * (v_pref - v) / relax_time, ca.SX.zeros(2))


def padded_knots(goal: Sequence[float] | None, leader: Sequence[Sequence[float]] | None, n_knots: int) -> list[list[float]]:
    """An agent's target as n_knots knots (t, x, y): a goal is one knot, paths wait at the end.

    No target: zeros (the has_target flag switches the force off).
    """
    if leader:
        knots = [list(map(float, k)) for k in leader]
    elif goal is not None:
        knots = [[0.0, float(goal[0]), float(goal[1])]]
    else:
        return [[float(k), 0.0, 0.0] for k in range(n_knots)]
    last = knots[-1]
    knots += [[last[0] + k + 1.0, last[1], last[2]] for k in range(n_knots - len(knots))]
    return knots


def degrees(angle: float) -> float:
    return math.radians(angle)

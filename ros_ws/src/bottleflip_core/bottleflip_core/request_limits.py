"""Limits on every request that makes a node work: the one definition of each.

A request over a limit is refused before any work starts, with a message
naming the field, its value and the limit (`over_limit`), e.g.
"trajectory: 3600 s long, limit 30 s". Used by the message conversions
(bottleflip_core.msg_conversions), the simulator's execution checks
(bottleflip_sim.execution) and the planner's and executive's request checks.
No ROS import.

Why these values: the longest motion the system plans (approach, grasp and
lift) lasts about 6 s and a swing about 2 s, with 50-250 knots; the
simulator samples every trajectory at 1 kHz, so 30 s is 30 000 control steps
(about 15-60 s of wall time on a loaded 2-core machine at rate 0). A grasp
has 2 gripper events, a throw 1. One flip is near the edge of what the arm
can do (docs/ARCHITECTURE.md), more than 3 are out of reach.
"""
from __future__ import annotations

from bottleflip_core.targets import TargetError, check_target

# ExecuteTrajectory (the simulator).
MAX_TRAJECTORY_DURATION_S = 30.0      # time_from_start of the last point, s
MAX_TRAJECTORY_POINTS = 10_000        # knots of one trajectory
MAX_GRIPPER_EVENTS = 16               # gripper events of one trajectory
# A gripper event after the trajectory's last point would extend the motion
# without a reference to follow: events must lie on the trajectory's time axis.
GRIPPER_EVENT_AFTER_END_S = 0.0

# Positions the planner is asked to reach (a release pose, a cap pose): the
# iiwa 7 with the gripper reaches ~1.2 m from its base; a position farther
# than this is refused before any IK or NLP runs (1e308 took 15 s of IK).
MAX_WORKSPACE_DISTANCE_M = 2.0

# Throw and the planner's requests.
MIN_FLIPS = 1
MAX_FLIPS = 3

# A number in a refusal is short (fmt): never a 309-digit float or an array's repr.


def fmt(v) -> str:
    """A value for a message: a float as Python writes it when that is short
    ('3600.0', '-1.0', '1e+308', 'nan'), else with 4 significant digits
    ('1.745' for 1.7453292519943295); integers in full below 1e12; sequences as '[a, b, c]' of such numbers (at most 8
    shown), anything else by str() cut to 60 characters."""
    if isinstance(v, bool):
        return str(v)
    if hasattr(v, '__index__') and not hasattr(v, '__len__'):   # int, numpy integers
        return str(int(v)) if abs(int(v)) < 10 ** 12 else f'{float(v):.4g}'
    if isinstance(v, float) or hasattr(v, '__float__') and not hasattr(v, '__len__'):
        r = repr(float(v))
        return r if len(r) <= 10 else f'{float(v):.4g}'
    if hasattr(v, 'tolist'):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        items = [fmt(x) for x in list(v)[:8]]
        more = ', ...' if len(v) > 8 else ''
        return '[' + ', '.join(items) + more + ']'
    s = str(v)
    return s if len(s) <= 60 else s[:57] + '...'


def over_limit(field: str, value, limit, unit: str = '', what: str = '') -> str:
    """The refusal text of a value over its limit: '<field>: <value><unit>
    <what>, limit <limit><unit>' (what e.g. 'long', 'points')."""
    u = f' {unit}' if unit else ''
    w = f' {what}' if what else ''
    return f'{field}: {fmt(value)}{u}{w}, limit {fmt(limit)}{u}'


def check_flips(n, field: str = 'flips') -> int:
    """The number of flips of a request as an int in [MIN_FLIPS, MAX_FLIPS];
    raises ValueError naming the field (also for a bool or a non-integer)."""
    if isinstance(n, bool) or not hasattr(n, '__index__'):
        raise ValueError(f'{field}: {fmt(n)} is not a whole number')
    n = int(n)
    if not MIN_FLIPS <= n <= MAX_FLIPS:
        raise ValueError(f'{field}: {fmt(n)} not in [{MIN_FLIPS}, {MAX_FLIPS}]')
    return n


def check_throw_request(p_W_target, flips, reset_scene: bool, randomize_bottle: bool, target_limits) -> None:
    """Everything about a /throw request that can be checked before anything
    moves: flips (check_flips), the target (p_W_target (3,) m, world; None =
    the scenario's) against the planner's target limits (target_limits: a
    bottleflip_core.targets.TargetLimits, planner.yaml `targets:`), and
    randomize_bottle only with reset_scene (it would be ignored). Raises
    ValueError (TargetError for the target) naming the field."""
    check_flips(flips)
    if randomize_bottle and not reset_scene:
        raise ValueError('randomize_bottle: set without reset_scene (it would be ignored)')
    if p_W_target is not None:
        try:
            check_target(p_W_target, target_limits)
        except TargetError as e:
            raise TargetError(f'target: {e}') from None


__all__ = ['MAX_TRAJECTORY_DURATION_S', 'MAX_TRAJECTORY_POINTS', 'MAX_GRIPPER_EVENTS',
           'GRIPPER_EVENT_AFTER_END_S', 'MAX_WORKSPACE_DISTANCE_M', 'MIN_FLIPS', 'MAX_FLIPS', 'fmt',
           'over_limit', 'check_flips', 'check_throw_request']

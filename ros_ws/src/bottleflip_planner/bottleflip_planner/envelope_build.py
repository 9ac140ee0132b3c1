"""Measure the planner's envelope (bottleflip_planner.envelope): run the
release stage (`planner_services.release_stage`, what /plan_release,
/plan_throw's first attempt and the executive's target check solve) over a
grid of distances per platform height and azimuth, then bisect each edge.
The whole throw's envelope (`build_throw_envelope`): /plan_throw's NLP path
(throw_planner.plan_throw: every attempt, release and swing, from the default
start) walked inwards from each edge of the release table's cell.

No ROS import. Slow (an infeasible target costs a full release solve,
4-7 s): run it from bench/build_envelope.py, not at start-up.
"""
from __future__ import annotations

import time

import numpy as np

from bottleflip_planner.envelope import Cell, EnvelopeTable, envelope_key
from bottleflip_planner.planner_services import REFUSALS, release_stage

FAR_M = 1.0e3      # "no failure beyond": stands for +infinity in the table


def reaches(scenario, config, distance_m, height_m, azimuth_deg) -> bool:
    """Does the release stage plan a one-flip release to this target?"""
    az = np.radians(azimuth_deg)
    p = np.array([distance_m * np.cos(az), distance_m * np.sin(az), height_m])
    try:
        release_stage(scenario, config, p, 1, use_envelope=False)
        return True
    except REFUSALS:
        return False


def measure_cell(scenario, config, height_m, azimuth_deg, distances, refine_m=0.125,
                 skip=None, log=None) -> Cell:
    """One cell: the release stage at each of `distances` (ascending; those
    for which skip(distance) is true count as failures without a solve: the
    physical bound rules them out), then each edge bisected until the gap
    between a success and a failure is <= refine_m."""
    def probe(d):
        if skip is not None and skip(d):
            return False
        t = time.perf_counter()
        ok = reaches(scenario, config, d, height_m, azimuth_deg)
        if log:
            log(f'  z {height_m:+.2f} az {azimuth_deg:+5.0f} d {d:.3f}: {"ok" if ok else "--"} '
                f'({time.perf_counter() - t:.1f} s)')
        return ok
    res = {float(d): probe(float(d)) for d in distances}
    ok = sorted(d for d, v in res.items() if v)
    if not ok:
        return Cell(None, None, 0.0, FAR_M, [])
    lo, hi = ok[0], ok[-1]
    below = [d for d, v in res.items() if not v and d < lo]
    above = [d for d, v in res.items() if not v and d > hi]
    lo_out = max(below) if below else 0.0
    hi_out = min(above) if above else FAR_M
    if below:
        lo, lo_out = _bisect_edge(lo, lo_out, probe, refine_m, ok)
    if above:
        hi, hi_out = _bisect_edge(hi, hi_out, probe, refine_m, ok)
    return Cell(lo, hi, lo_out, hi_out, sorted(set(ok)))


def _bisect_edge(inside: float, outside: float, probe, refine_m: float, reached: list) -> tuple[float, float]:
    """Narrow the edge between a reached distance `inside` and a failed one
    `outside` (m) to refine_m by bisection; reached distances are appended to
    `reached`. Returns the new (inside, outside)."""
    while abs(outside - inside) > refine_m + 1e-9:
        mid = round(0.5 * (inside + outside), 4)
        if probe(mid):
            inside = mid
            reached.append(mid)
        else:
            outside = mid
    return inside, outside


def build_envelope(scenario, config, heights_m, azimuths_deg, distances, refine_m=0.125,
                   skip=None, log=None) -> EnvelopeTable:
    """The table over heights x azimuths; skip(height, distance) as in
    measure_cell. Cells are measured in order of height, then azimuth."""
    t0 = time.perf_counter()
    cells = {}
    for h in heights_m:
        for a in azimuths_deg:
            sk = None if skip is None else (lambda d, h=h: skip(h, d))
            cells[(float(h), float(a))] = measure_cell(scenario, config, float(h), float(a), distances,
                                                       refine_m, sk, log)
            if log:
                c = cells[(float(h), float(a))]
                log(f'{scenario.profile_name} z {h:+.2f} az {a:+5.0f}: reached {c.lo}-{c.hi} m '
                    f'(fails at {c.lo_out} / {c.hi_out})')
    return EnvelopeTable(envelope_key(scenario, config), scenario.profile_name,
                         [float(h) for h in heights_m], [float(a) for a in azimuths_deg], cells,
                         meta={'distances_m': [float(d) for d in distances], 'refine_m': refine_m,
                               'build_time_s': time.perf_counter() - t0,
                               'built': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())})


def fresh_release_state() -> None:
    """Empty the release NLP's warm-start libraries (arm_nlp.clear_warm_starts; the
    built NLPs stay): the next release solve starts as in a fresh process. The
    release NLP keeps each solution as a start for the next targets, so a long walk
    over targets is history-dependent: a build worker that had planned ~60 targets
    at z -0.3 and 0 failed every target at z +0.3, azimuth -90..0 deg, that a fresh
    process plans (2.25 m at -30 and 0 deg)."""
    from bottleflip_planner.release.arm_nlp import clear_warm_starts
    clear_warm_starts()


def throw_reaches(scenario, config, distance_m, height_m, azimuth_deg, start, fresh: bool = True,
                  why: list | None = None) -> bool:
    """Does /plan_throw's NLP path (every attempt, release and swing; no fast path,
    no table) plan a one-flip throw to this target from `start` (DefaultStart)?
    fresh: from an empty release warm-start library (fresh_release_state), so that
    the answer does not depend on the targets probed before; why: gets the refusal."""
    from dataclasses import replace
    from bottleflip_planner.throw_planner import plan_throw
    az = np.radians(azimuth_deg)
    p = np.array([distance_m * np.cos(az), distance_m * np.sin(az), height_m])
    if fresh:
        fresh_release_state()
    try:
        plan_throw(scenario, p, 1, start.q, start.X_GB, replace(config, plan_library=False))
        return True
    except REFUSALS as e:
        if why is not None:
            why.append(str(e)[:400])
        return False


def measure_throw_cell(release_cell: Cell, probe, grid, refine_m=0.125) -> Cell:
    """One cell of the whole throw's table from the release table's cell: the grid
    distances the release stage reached (release_cell.lo..hi) probed from each end
    inwards until one is reached, each edge then bisected to refine_m. A distance
    the release stage fails cannot be thrown, so the release cell's lo_out / hi_out
    bound the cell when the first probe from that end is reached. probe(d) -> bool."""
    if release_cell.lo is None:
        return Cell(None, None, 0.0, FAR_M, [])
    inside = [d for d in grid if release_cell.lo - 1e-9 <= d <= release_cell.hi + 1e-9]
    for end in (release_cell.lo, release_cell.hi):
        if all(abs(end - d) > 1e-9 for d in inside):
            inside.append(end)
    inside = sorted(inside)
    res = {}
    lo = lo_out = None
    for d in inside:
        res[d] = probe(d)
        if res[d]:
            lo = d
            break
        lo_out = d
    if lo is None:
        return Cell(None, None, 0.0, FAR_M, [])
    hi = hi_out = None
    for d in reversed(inside):
        if d in res:
            ok = res[d]
        else:
            ok = res[d] = probe(d)
        if ok:
            hi = d
            break
        hi_out = d
    reached = [d for d, v in res.items() if v]
    if lo_out is None:
        lo_out = release_cell.lo_out
    else:
        lo, lo_out = _bisect_edge(lo, lo_out, probe, refine_m, reached)
    if hi_out is None:
        hi_out = release_cell.hi_out
    else:
        hi, hi_out = _bisect_edge(hi, hi_out, probe, refine_m, reached)
    return Cell(lo, hi, lo_out, hi_out, sorted(set(reached)))


__all__ = ['build_envelope', 'measure_cell', 'reaches', 'FAR_M', 'throw_reaches', 'measure_throw_cell',
           'fresh_release_state']

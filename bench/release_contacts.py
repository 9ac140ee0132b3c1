"""Replay throws of a campaign and print, millisecond by millisecond after the
release command, where the cap is in the gripper frame, how far the fingers
have opened and which finger touches the bottle with what normal force.

    nice -n 10 python bench/release_contacts.py RUN_DIR/records.jsonl INDEX [INDEX ...] [--ms 80]

RUN_DIR is an `evaluate.py --out` directory (in-process campaign on the
nominal world; the campaign's --seed is read from its summary.json). The
replay runs the record's task again (same seed, same target), so its outcome
is the campaign's up to the swing NLP's CPU-time cap. The simulator is only
observed (contact queries after each physics step), never changed.

Columns: t after the open command (ms); cap_G: the cap centre (bottle z_B =
cap_z) in the TCP frame G (mm; x_G is the closing direction, z_G out of the
fingertips); v_rel_G, w_rel_G: the cap point's velocity (m/s) and the bottle's
angular velocity (rad/s) relative to the gripper, in G; axis_G: the bottle's z_B in G; fingers: each finger's pad
distance from the centre line (mm); then each robot link the bottle touches,
its contact point in G (mm) and normal force (N). A clean release: the cap
moves out along +z_G within ~40 ms and the contacts end within ~5 ms.
"""
from __future__ import annotations

import argparse
import json
import os

import numpy as np
import pybullet as p

import _paths  # noqa: F401  (workspace packages on sys.path)

from bottleflip_executive import campaign_engines as ce  # noqa: E402
from bottleflip_sim import outcome as om  # noqa: E402
from bottleflip_sim import scene as scene_mod  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records')
    ap.add_argument('index', type=int, nargs='+')
    ap.add_argument('--replan', action='store_true', help='plan again even when the campaign saved the plan')
    ap.add_argument('--ms', type=float, default=80.0, help='how long after the open command to print')
    args = ap.parse_args()
    recs = {}
    with open(args.records) as f:
        for line in f:
            r = json.loads(line)
            recs[r['index']] = r
    with open(os.path.join(os.path.dirname(args.records), 'summary.json')) as f:
        seed0 = int(json.load(f)['seed'])
    state = {'scene': None, 't0': None}
    contacts = scene_mod.Scene.bottle_contacts
    release, update = om.ThrowMonitor.release, om.ThrowMonitor.update

    def bottle_contacts(self):
        state['scene'] = self
        return contacts(self)

    def on_release(self, st):
        state['t0'] = st.t
        return release(self, st)

    def on_update(self, st, dt, touching):
        sc, t0 = state['scene'], state['t0']
        if t0 is not None and sc is not None and st.t - t0 <= args.ms * 1e-3:
            _print_step(sc, st.t - t0)
        return update(self, st, dt, touching)

    scene_mod.Scene.bottle_contacts = bottle_contacts
    om.ThrowMonitor.release, om.ThrowMonitor.update = on_release, on_update
    setup = ce.make_setup()
    for i in args.index:
        r = recs[i]
        state['t0'] = None
        saved = ce.plan_path(os.path.join(os.path.dirname(args.records), 'plans'), i)
        plan = None
        if os.path.exists(saved) and not args.replan:
            plan = ce.load_plan(saved)
            if ce.plan_digest(plan) != r.get('plan_digest'):
                raise SystemExit(f'{saved}: plan digest {ce.plan_digest(plan)} is not the record\'s {r.get("plan_digest")}')
            print(f'(executing the saved plan {saved}, digest {r.get("plan_digest")})')
        print(f'== throw {i}: target {np.round(r["target"], 3).tolist()}, campaign outcome '
              f'{r["failure_reason"] or "success"}')
        task = ce.ThrowTask(i, seed0 * 100003 + i, tuple(r['target']))
        out = ce.run_throw_task(task, setup) if plan is None else ce.run_saved_plan(task, setup, plan)
        print(f'replayed: {out["failure_reason"] or "success"}: {out["message"]}; '
              f'separation {out.get("release_error", {}).get("dt_s", float("nan")) * 1e3:.0f} ms after the command')


def _print_step(sc, t: float) -> None:
    ls = p.getLinkState(sc.robot, sc.tcp_link, computeLinkVelocity=True, computeForwardKinematics=True,
                        physicsClientId=sc.client)
    p_G, R_G = np.array(ls[4]), np.array(p.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
    pb, qb = p.getBasePositionAndOrientation(sc.bottle, physicsClientId=sc.client)
    R_B = np.array(p.getMatrixFromQuaternion(qb)).reshape(3, 3)
    cap = np.array(pb) + R_B @ [0.0, 0.0, sc.sc.bottle.cap_z_m]
    vb, wb = (np.array(x) for x in p.getBaseVelocity(sc.bottle, physicsClientId=sc.client))
    v_cap = vb + np.cross(wb, cap - np.array(pb))          # the cap point's velocity (W)
    v_tcp, w_tcp = np.array(ls[6]), np.array(ls[7])
    v_rel_G = R_G.T @ (v_cap - v_tcp - np.cross(w_tcp, cap - p_G))   # as seen from the gripper
    fingers = [p.getJointState(sc.robot, j, physicsClientId=sc.client)[0] for j in sorted(sc.finger_link_ids)]
    names = {v: k for k, v in sc.link_index.items()}
    touch = []
    for cp in p.getContactPoints(bodyA=sc.bottle, bodyB=sc.robot, physicsClientId=sc.client):
        where = R_G.T @ (np.array(cp[5]) - p_G)
        touch.append(f'{names.get(cp[4], cp[4])} {np.round(where * 1e3, 1).tolist()} {cp[9]:.1f} N')
    print(f'{t * 1e3:5.1f} ms  cap_G {np.round(R_G.T @ (cap - p_G) * 1e3, 1).tolist()}  '
          f'v_rel_G {np.round(v_rel_G, 3).tolist()}  w_rel_G {np.round(R_G.T @ (wb - w_tcp), 2).tolist()}  '
          f'axis_G {np.round(R_G.T @ R_B[:, 2], 3).tolist()}  fingers {np.round(np.array(fingers) * 1e3, 1).tolist()}  '
          + ('; '.join(touch) if touch else 'free'))


if __name__ == '__main__':
    main()

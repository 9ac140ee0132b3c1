#!/usr/bin/env python3
"""How fast a target outside the planner's envelope is refused: the release
stage (what /plan_release and the executive's target check run) with the
envelope lookup and without it (the NLP alone), on targets outside the
packaged tables, both profiles. A warm-up solve per profile and height first
(the NLPs are built once per process, as in a running planner node).

Usage: nice -n 10 python bench/bench_envelope_refusal.py
Writes bench/results/envelope_refusal.json.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.planner_services import REFUSALS, envelope_for, release_stage  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = [('iiwa7', (3.9, 0.0, -0.2)), ('iiwa7', (1.1, 0.3, 0.0)), ('iiwa7', (2.0, 0.5, 0.3)),
         ('iiwa7', (3.5, -1.5, -0.1)), ('iiwa14', (2.0, 0.0, 0.0)), ('iiwa14', (2.5, 1.0, -0.3))]


def timed(sc, cfg, p, use):
    t = time.perf_counter()
    try:
        release_stage(sc, cfg, np.array(p), 1, use_envelope=use)
        out = 'planned'
    except REFUSALS as e:
        out = str(e)
    return time.perf_counter() - t, out


def main():
    cfg = default_planner_config()
    rows = []
    warmed = set()
    for prof, p in CASES:
        sc = load_scenario().with_profile(prof)
        table, msg = envelope_for(sc, cfg)
        if (prof, p[2]) not in warmed:
            timed(sc, cfg, (2.2, 0.0, p[2]), False)       # builds the NLPs and the warm library
            warmed.add((prof, p[2]))
        t_env, m_env = timed(sc, cfg, p, True)
        t_nlp, m_nlp = timed(sc, cfg, p, False)
        rows.append({'profile': prof, 'target': list(p), 'with_envelope_s': t_env, 'message': m_env,
                     'nlp_alone_s': t_nlp, 'nlp_message': m_nlp, 'table': msg})
        print(f'{prof:7s} {str(p):20s} envelope {t_env * 1e3:7.2f} ms   NLP alone {t_nlp:6.2f} s   {m_env[:90]}',
              flush=True)
    out = os.path.join(ROOT, 'bench', 'results', 'envelope_refusal.json')
    with open(out, 'w') as f:
        json.dump({'rows': rows, 'command': 'nice -n 10 python bench/bench_envelope_refusal.py',
                   'load_average': os.getloadavg()}, f, indent=1)
    print('wrote', out)


if __name__ == '__main__':
    main()

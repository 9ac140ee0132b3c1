"""A small real campaign through bench/evaluate.py, and the report built from it."""
import json
import os
import subprocess
import sys

import numpy as np

from harness import ROOT


def test_small_campaign_records_and_report(tmp_path):
    out = tmp_path / 'campaign'
    r = subprocess.run([sys.executable, os.path.join(ROOT, 'bench', 'evaluate.py'), '--n', '2', '--workers', '1',
                        '--distance', '2.0', '2.2', '--azimuth', '-10', '10', '--seed', '5', '--out', str(out),
                        '--report', '--video', '1'],
                       capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = (out / 'records.jsonl').read_text().splitlines()
    recs = [json.loads(x) for x in lines]
    assert [x['index'] for x in recs] == [0, 1]
    for rec in recs:
        assert 2.0 <= rec['target_distance_m'] <= 2.2
        assert -10 <= rec['target_azimuth_deg'] <= 10
        assert rec['wall_time_s'] > 0 and rec['sim_time_s'] > 1.0
        assert isinstance(rec['success'], bool) and rec['phase']
        if rec['success']:
            assert rec['outcome']['landing_error'] < 0.1
        else:
            assert rec['failure_reason'], rec
    csv = (out / 'records.csv').read_text().splitlines()
    assert len(csv) == 3
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['throws'] == 2
    assert summary['successes'] == sum(x['success'] for x in recs)
    report = (out / 'report.md').read_text()
    assert f'{summary["successes"]}/2' in report
    for png in ('success_map.png', 'landing_scatter.png', 'flip_tilt_hist.png', 'release_planned_vs_actual.png',
                'phase_timings.png', 'failure_reasons.png'):
        assert (out / png).stat().st_size > 5000, png
    gif = out / 'videos' / 'throw_0001.gif'
    assert gif.stat().st_size > 50_000


def test_in_envelope_targets_and_the_height_table():
    """evaluate.py --in-envelope draws its targets where the packaged iiwa 7 whole-throw
    table shows them reached; the report tabulates success per height, azimuth and distance."""
    sys.path.insert(0, os.path.join(ROOT, 'bench'))
    import evaluate
    import report

    class Args:
        profile, scenario, planner_config = '', '', ''
    table = evaluate.throw_envelope_table(Args())
    tasks = evaluate.make_tasks(60, 3, None, set(), envelope=table)
    assert len(tasks) == 60
    assert all(table.certified(t.target) for t in tasks)
    zs = [t.target[2] for t in tasks]
    assert min(zs) < -0.1 and max(zs) > 0.1                  # every height band is drawn from
    recs = [{'target': list(t.target), 'success': i % 3 != 0,
             'target_azimuth_deg': float(np.degrees(np.arctan2(t.target[1], t.target[0]))),
             'target_distance_m': float(np.hypot(t.target[0], t.target[1]))} for i, t in enumerate(tasks)]
    lines = report.success_table(recs)
    text = '\n'.join(lines)
    assert 'height \\ azimuth' in text and 'height \\ distance' in text
    # the 'all' column of the three height rows adds up to every throw
    alls = [ln.rsplit('|', 2)[1].strip() for ln in lines if ln.startswith('| -0.3') or ln.startswith('| -0.1')
            or ln.startswith('| +0.1')]
    assert sum(int(a.split('/')[1]) for a in alls) == 2 * 60
    assert sum(int(a.split('/')[0]) for a in alls) == 2 * sum(r['success'] for r in recs)

"""A small real campaign through bench/evaluate.py, and the report built from it."""
import json
import os
import subprocess
import sys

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

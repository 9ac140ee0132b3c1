"""Ctrl-C in a campaign that throws in its own process (bench/learning_campaign.py,
campaign_engines.StopAfterThrow): the running throw finishes and is kept, no
later throw starts, and the campaign exits 0 with its report; the same command
again runs the missing throws, the learner going on from its saved state. Before, CasADi
turned a SIGINT that arrived inside a solve into a failed plan and the
campaign went on; elsewhere in a throw it died with a traceback (this test
failed so on the code before StopAfterThrow)."""
from __future__ import annotations

import json
import os
import signal
import time

from harness import ROOT, python_exe


def _records(path: str) -> list:
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def test_ctrl_c_mid_campaign_keeps_the_running_throw_and_stops(ros, tmp_path):
    out = tmp_path / 'campaign'
    cmd = [python_exe(), os.path.join(ROOT, 'bench', 'learning_campaign.py'),
           '--worlds', '1', '--throws-per-world', '4', '--seed', '913',
           '--water-model', 'rigid', '--modes', 'learn', '--out', str(out)]
    proc = ros.start('campaign', cmd)
    path = str(out / 'records_learn.jsonl')
    deadline = time.monotonic() + 240.0
    while len(_records(path)) < 1 and proc.alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(_records(path)) == 1, f'no first throw within 240 s:\n{proc.log()}'
    time.sleep(1.0)                              # inside throw 2 (a throw takes > 5 s)
    os.killpg(proc.pid, signal.SIGINT)
    proc.popen.wait(180)
    proc.stopped = True
    log = proc.log()
    assert proc.popen.returncode == 0, log
    assert 'stopping after the running throw' in log and 'interrupted: the finished throws are kept' in log, log
    recs = _records(path)
    assert len(recs) == 2, log                   # the running throw finished, no third started
    assert 'nterrupt' not in json.dumps(recs[1]), recs[1].get('message')
    learned = recs[1]['learning']
    again = ros.start('campaign_again', cmd)
    again.popen.wait(240)
    again.stopped = True
    log = again.log()
    assert again.popen.returncode == 0, log
    assert 'resumed with the learner state' in log, log
    recs = _records(path)
    assert [r['index'] for r in recs] == [0, 1, 2, 3], log
    # throw 3 (the first after the restart) was aimed with what throw 2 taught
    used = recs[2]['correction']
    assert any(abs(v) > 0 for v in learned['correction'].values()), learned
    assert all(abs(used[k] - v) < 1e-9 for k, v in learned['correction'].items()), (used, learned)

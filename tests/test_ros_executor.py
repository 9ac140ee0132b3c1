"""bottleflip_core.ros_executor.SteadyMultiThreadedExecutor, in a real node
process (tests/nodes/executor_probe.py): every message delivered exactly
once and in order, and callbacks still run while another callback of the
reentrant group blocks (the executive's /throw runs for seconds while
/joint_states keep arriving). Its CPU saving is measured by
bench/bench_executor.py, not asserted here."""
import json
import os
import subprocess
import sys

from harness import ROOT

PROBE = os.path.join(ROOT, 'tests', 'nodes', 'executor_probe.py')


def test_steady_executor_delivers_everything_once_while_a_callback_blocks(ros):
    r = subprocess.run([sys.executable, PROBE, 'steady', '--rate', '100', '--seconds', '3', '--block', '1.5'],
                       env=ros.env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['published'] >= 30, out          # the publishing timer ran
    assert out['received'] == out['published'], out
    assert out['duplicates'] == 0 and out['in_order'], out
    assert out['block_done'], out
    assert out['received_while_blocked'] >= 5, out   # the subscription was served during the 1.5 s block

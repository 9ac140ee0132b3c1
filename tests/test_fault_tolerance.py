"""A dead node no longer takes the system down (issue 16, item 2).

One stack under scripts/start_all.sh (--max-restarts 1), the kills in
sequence, each with SIGKILL by PID in the middle of a /throw:

- the simulator while it executes the grasp, perception while the throw
  waits for its detection: each /throw is answered within 5 s of the kill,
  success=false, naming the dead node and the phase;
- start_all.sh restarts the node (logged with its exit code) and checks it is
  warm and answering; every other node keeps its PID;
- the next throw, after both restarts, succeeds;
- a node dying past its restart limit stops the whole stack, and says so.

The planner too, and a successful throw after every kill, in
bench/fault_ros.py (about 5 minutes: the planner's restart includes its
warm-up; too slow for the suite).
"""
import os
import re
import time

import pytest

from supervised_stack import NODES, SupervisedStack

ANSWER_BOUND_S = 5.0
LATE_ATTEMPTS = 3    # throws in which the kill may come too late before the test gives up
# node, the phase it is killed in, the phase the throw then fails in (the one waiting on it)
KILLS = (('sim', 'grasp', 'grasp'), ('perception', 'reset', 'perceive'))
PERCEPTION_THROTTLE_S = 3.5    # start_all.sh --param: kept by the restarted process too


def _perception_throttle(stack) -> str:
    r = stack.env.ros2('param', 'get', '/perception_node', 'log_throttle_s')
    return r.stdout.strip() + r.stderr.strip()


@pytest.fixture(scope='module')
def stack(tmp_path_factory, request):
    s = SupervisedStack(str(tmp_path_factory.mktemp('supervised')), max_restarts=1,
                        extra_args=['--param', f'perception:log_throttle_s:={PERCEPTION_THROTTLE_S}'])
    try:
        s.wait_ready(timeout=400)
        yield s
    finally:
        failed = request.session.testsfailed
        logs = (s.output() + '\n' + s.node_logs()) if failed else ''
        s.close()
        if logs:
            print(f'\n----- start_all.sh and node logs -----\n{logs}')


def _assert_named_answer(res, node, phase):
    r = res.response
    assert r.success is False, f'the throw succeeded although {node} was killed in {phase}'
    assert res.kill_to_answer_s <= ANSWER_BOUND_S, \
        f'answered {res.kill_to_answer_s:.1f} s after {node} died (bound {ANSWER_BOUND_S} s): {r.message}'
    assert r.phase == phase, f'failed in {r.phase}, not {phase}: {r.message}'
    # died during the phase that waits on it, or before it and already restarted (a node lost during the
    # throw fails it either way)
    assert f'{node} node died during {phase}' in r.message or \
        f'{node} node died during the throw and was restarted before {phase}' in r.message, r.message


def test_killed_nodes_are_named_restarted_and_recovered(stack):
    before = stack.pids()
    assert set(before) == set(NODES), stack.output()
    assert _perception_throttle(stack) == f'Double value is: {PERCEPTION_THROTTLE_S}'
    for i, (node, kill_phase, phase) in enumerate(KILLS):
        for attempt in range(LATE_ATTEMPTS):
            # killed only while the throw still needs the node: on a loaded machine the phase message can
            # arrive after the throw left the phase that waits on it (CI: a throw past 'perceive' when
            # 'reset' arrived succeeded without perception); such a throw kills nothing and is repeated
            res = stack.throw(seed=i + 10 * attempt, kill=node, at_phase=kill_phase, before_phase=phase)
            if res.killed:
                break
            print(f'{node}: the phase {kill_phase} arrived after the throw had passed {phase} '
                  f'(phases {res.phases}); throwing again')
        assert res.killed, f'{node} was never killed before {phase} in {LATE_ATTEMPTS} throws: {res.phases}'
        print(f'{node} killed in {kill_phase}: answered after {res.kill_to_answer_s:.2f} s: {res.response.message}')
        _assert_named_answer(res, node, phase)
        out = stack.wait_output(rf'\[start_all\] {node} ready again', timeout=400)
        line = re.search(rf'\[start_all\] {node} \(pid {res.killed_pid}\) died \(([^)]*)\); restarting it \(1/1\)',
                         out)
        assert line and 'signal KILL' in line.group(1), out
        now = stack.pids()
        assert now[node] != res.killed_pid
        assert all(now[n] == before[n] for n in now if n not in [k[0] for k in KILLS[:i + 1]]), (before, now)
    assert _perception_throttle(stack) == f'Double value is: {PERCEPTION_THROTTLE_S}'   # the new process
    res = stack.throw(seed=len(KILLS))
    r = res.response
    assert r.success, f'the throw after the restarts failed in {r.phase}: {r.message}'
    assert r.phase == 'done' and r.outcome.upright


def test_past_the_restart_limit_the_stack_stops(stack):
    pids = stack.pids()
    os.kill(pids['perception'], 9)
    out = stack.wait_output(r'perception \(pid \d+\) died \(exit code 137, signal KILL\); restarted 1 times '
                            r'already \(--max-restarts 1\): stopping everything', timeout=30)
    assert stack.proc.popen.wait(30) == 1, out
    end = time.monotonic() + 15
    while time.monotonic() < end and any(os.path.exists(f'/proc/{p}') for p in pids.values()):
        time.sleep(0.2)
    left = [n for n, p in pids.items() if os.path.exists(f'/proc/{p}')]
    assert not left, f'still running after the stop: {left}'

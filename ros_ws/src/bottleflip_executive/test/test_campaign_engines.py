"""The engine-independent parts of campaign_engines: worker set-up from a
scenario file, the per-thread warm backend cache, and the record of a throw
whose worker died, the local pool with a worker that dies (the Dask engine
itself: tests/test_campaign_dask.py)."""
import os
import threading
import time

import pytest

from bottleflip_core.scenario import ScenarioError, load_scenario
from bottleflip_executive import campaign
from bottleflip_executive import campaign_engines as engines


def test_setup_carries_the_scenario_as_data(tmp_path):
    path = tmp_path / 'sc.yaml'
    path.write_text('gripper:\n  grip_force_n: 61.5\n')
    setup = engines.make_setup('iiwa14', str(path))
    assert setup.scenario_overrides == {'gripper': {'grip_force_n': 61.5}}
    path.unlink()                                   # a remote worker has no copy of the file
    sc = engines.load_setup_scenario(setup)
    assert sc.gripper.grip_force_n == 61.5 and sc.profile_name == 'iiwa14'
    assert sc.gripper.max_force_n == load_scenario().gripper.max_force_n
    assert setup.key() == engines.WorkerSetup('iiwa14', {'gripper': {'grip_force_n': 61.5}}, '/elsewhere').key()
    assert setup.key() != engines.WorkerSetup('iiwa14').key()
    bad = tmp_path / 'bad.yaml'
    bad.write_text('gripper:\n  grip_forse_n: 1.0\n')
    with pytest.raises(ScenarioError, match='grip_forse_n'):   # on the client, before any worker
        engines.make_setup('', str(bad))


def test_backend_is_built_once_per_thread_and_setup():
    setup = engines.WorkerSetup()
    b1 = engines.worker_backend(setup)
    assert engines.worker_backend(setup) is b1          # warm: the same World and planner
    other = []
    t = threading.Thread(target=lambda: other.append(engines.worker_backend(setup)))
    t.start()
    t.join()
    assert other[0] is not b1 and other[0].world.client != b1.world.client


def test_lost_throw_record_is_a_campaign_record():
    task = engines.ThrowTask(3, 42, (2.0, 0.5, 0.0))
    rec = engines.lost_throw_record(task, 'iiwa7', 'worker_died', engines.WORKER_DIED, 'killed', 4.0,
                                    worker_deaths=2)
    assert rec['index'] == 3 and rec['seed'] == 42 and rec['success'] is False
    assert rec['target'] == [2.0, 0.5, 0.0] and abs(rec['target_distance_m'] - 2.0616) < 1e-4
    assert rec['worker_deaths'] == 2 and rec['failure_reason'] == 'worker died'
    ok = {'index': 0, 'success': True, 'phase': 'done', 'failure_reason': '', 'wall_time_s': 5.0}
    s = campaign.summarize([ok, rec])
    assert s['throws'] == 2 and s['successes'] == 1 and s['failure_reasons'] == {'worker died': 1}
    assert engines.throw_key(task, 1) != engines.throw_key(task, 0)


def test_saved_plan_round_trips_with_its_digest(tmp_path):
    """evaluate.py --save-plans: the pickled plan is the one the record's digest names."""
    import numpy as np
    from bottleflip_core.trajectory import JointTrajectoryData
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    from types import SimpleNamespace
    q = np.linspace(0, 1, 14).reshape(2, 7)
    plan = SimpleNamespace(swing=SimpleNamespace(traj=JointTrajectoryData(ARM_JOINT_NAMES, [0.0, 0.5], q),
                                                 t_release=0.25), release=None)
    path = engines.save_plan(plan, engines.plan_path(str(tmp_path / 'plans'), 7))
    assert path.endswith('plans/throw_0007.pkl')
    back = engines.load_plan(path)
    assert engines.plan_digest(back) == engines.plan_digest(plan)
    assert np.array_equal(back.swing.traj.q, q)
    with pytest.raises(ValueError, match='save_plans'):
        engines.make_setup(save_plans='some')
    with pytest.raises(ValueError, match='plan_dir'):
        engines.make_setup(save_plans='all')


POOL_FNS = '''
import os, time
def answer_or_die(job):
    task, setup = job
    if task.index == setup:
        os._exit(9)             # as the OS's OOM killer would end it: no exception, no answer
    time.sleep(0.05)
    return {'index': task.index, 'pid': os.getpid()}
'''


def test_a_dead_pool_worker_is_an_error_not_a_hang(tmp_path, monkeypatch):
    """The local pool (evaluate.py --workers N) with one worker killed: the
    campaign ends with PoolWorkerDied naming the throws not run and keeping
    the finished ones (multiprocessing.Pool waited for the dead worker forever)."""
    (tmp_path / 'pool_fns.py').write_text(POOL_FNS)
    monkeypatch.syspath_prepend(str(tmp_path))       # spawned workers get this sys.path
    import pool_fns
    tasks = [engines.ThrowTask(i, i, (2.0, 0.0, 0.0)) for i in range(6)]
    seen = []
    with pytest.raises(engines.PoolWorkerDied) as e:
        engines._in_pool(2, pool_fns.answer_or_die, [(t, 3) for t in tasks], seen.append, [], single=True)
    err = e.value
    assert 3 in err.not_run and 'pool worker process died' in str(err)
    assert sorted([r['index'] for r in err.records] + err.not_run) == list(range(6))
    assert sorted(r['index'] for r in seen) == [r['index'] for r in err.records]   # on_record had each


def test_the_pool_returns_every_record_sorted(tmp_path, monkeypatch):
    (tmp_path / 'pool_fns.py').write_text(POOL_FNS)
    monkeypatch.syspath_prepend(str(tmp_path))
    import pool_fns
    tasks = [engines.ThrowTask(i, i, (2.0, 0.0, 0.0)) for i in range(5)]
    out = engines._in_pool(2, pool_fns.answer_or_die, [(t, -1) for t in reversed(tasks)], None, [], single=True)
    assert [r['index'] for r in out] == list(range(5))
    assert len({r['pid'] for r in out}) <= 2


def test_ctrl_c_in_a_serial_campaign_stops_after_the_running_throw(monkeypatch):
    """StopAfterThrow: a SIGINT that arrives during a throw lets that throw
    finish (its record is kept, as returned, not a failure) and no later
    throw starts; the previous SIGINT handler is back afterwards."""
    import io
    import signal
    started = []

    def throw(task, setup):
        started.append(task.index)
        if task.index == 1:
            os.kill(os.getpid(), signal.SIGINT)     # Ctrl-C in the middle of throw 1
            time.sleep(0.05)
        return {'index': task.index, 'success': True}
    monkeypatch.setattr(engines, 'run_throw_task', throw)
    before = signal.getsignal(signal.SIGINT)
    tasks = [engines.ThrowTask(i, 100 + i, None) for i in range(4)]
    seen = []
    recs = engines.run_serial(tasks, None, on_record=seen.append)
    assert started == [0, 1] and [r['index'] for r in recs] == [0, 1] and seen == recs
    assert all(r['success'] for r in recs)
    assert signal.getsignal(signal.SIGINT) is before
    out = io.StringIO()
    with engines.StopAfterThrow(stream=out) as stop:
        assert not stop.requested
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert stop.requested and stop.requests == 1
    assert 'stopping after the running throw' in out.getvalue()

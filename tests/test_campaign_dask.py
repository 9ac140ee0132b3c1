"""Campaigns on Dask distributed (bench/evaluate.py --engine dask,
bottleflip_executive/campaign_engines.py): the same records as the local
pool, a worker killed mid-campaign costs only its throw, and the local
cluster listens on 127.0.0.1 only.

One local cluster (2 one-thread workers) is shared by the tests of this
module; the workers it runs are stopped by the fixture, also when a test
fails. Throws take ~3-8 s each on an idle machine.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time

import distributed
import numpy as np
import psutil
import pytest

from harness import ROOT
from bottleflip_executive import campaign
from bottleflip_executive import campaign_engines as engines
from bottleflip_executive.throw_sequence import PHASES

EVALUATE = os.path.join(ROOT, 'bench', 'evaluate.py')
REGION = {'distance_m': (2.0, 2.2), 'azimuth_deg': (-10.0, 10.0), 'height_m': (0.0, 0.0)}
REGION_ARGS = ['--distance', '2.0', '2.2', '--azimuth', '-10', '10']
KILL_AFTER_S = 1.5     # a throw is killed this long after its worker took it (a throw takes >= 3 s)
KEY_RE = re.compile(r'throw-(\d+)-\d+-try(\d+)$')


@pytest.fixture(scope='module')
def dask_cluster():
    cluster = engines.local_cluster(2)
    client = distributed.Client(cluster)
    try:
        yield cluster, client
    finally:
        client.close()
        cluster.close()


def worker_pids(cluster) -> dict:
    """{worker address: worker process PID}, from the cluster's nannies."""
    return {n.worker_address: n.process.pid for n in cluster.workers.values()
            if n.process is not None and n.process.pid and n.worker_address}


def wait_for_workers(client, n, timeout_s=60.0):
    t0 = time.monotonic()
    while len(client.scheduler_info()['workers']) < n:
        assert time.monotonic() - t0 < timeout_s, f'fewer than {n} Dask workers after {timeout_s} s'
        time.sleep(0.2)


def assert_loopback_only(cluster, client):
    """Every socket of the scheduler/nanny process (this one) and of every
    worker process is bound to 127.0.0.1, and every connection goes to it."""
    wait_for_workers(client, 2)
    pids = [os.getpid()] + list(worker_pids(cluster).values())
    assert len(pids) == 3, pids
    listening = []
    for pid in pids:
        for c in psutil.Process(pid).net_connections(kind='inet'):
            if c.status == psutil.CONN_LISTEN or not c.raddr:
                listening.append((pid, c.laddr.ip, c.laddr.port))
                assert c.laddr.ip == '127.0.0.1', f'pid {pid} listens on {c.laddr}'
            else:
                assert c.laddr.ip == '127.0.0.1' and c.raddr.ip == '127.0.0.1', f'pid {pid}: {c.laddr} -> {c.raddr}'
    # scheduler + its HTTP endpoints + 2 nannies here, a worker server in each worker
    assert len([x for x in listening if x[0] == os.getpid()]) >= 4, listening
    for pid in pids[1:]:
        assert any(x[0] == pid for x in listening), (pid, listening)
    return listening


def test_local_cluster_listens_on_loopback_only(dask_cluster):
    cluster, client = dask_cluster
    assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
    assert all(a.startswith('tcp://127.0.0.1:') for a in client.scheduler_info()['workers'])
    assert 'bokeh' not in sys.modules          # no dashboard application in this process
    assert cluster.scheduler.http_server.address == '127.0.0.1'
    listening = assert_loopback_only(cluster, client)
    assert 8787 not in [port for _, _, port in listening]   # not Dask's fixed dashboard port


def _rounded(x):
    if isinstance(x, float):
        return round(x, 9)
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    return x


def _stable(rec):
    """The fields of a record that the seeds, the plan and the physics decide
    (not timings, not which worker), to 1e-9: a World's clock is a running sum
    of steps, so times like settle_time differ in the 13th digit between a
    fresh World and one that threw before."""
    return _rounded({k: rec.get(k) for k in ('success', 'failure_reason', 'phase', 'target', 'placement',
                                             'plan_digest', 'release_planned', 'outcome', 'release_actual',
                                             'cap_error_m')})


def _campaign(tmp, name, *extra):
    out = tmp / name
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, EVALUATE, '--n', '2', '--workers', '2', '--seed', '5', *REGION_ARGS,
                        '--out', str(out), *extra], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    print(f'{name}: 2 throws in {time.monotonic() - t0:.1f} s')
    recs = campaign.read_records(str(out / 'records.jsonl'))
    return recs, json.loads((out / 'summary.json').read_text()), r.stderr


def test_dask_and_pool_give_the_same_outcomes(dask_cluster, tmp_path):
    """The same seeds on the local pool and on Dask (an existing cluster, via
    --scheduler) give the same records: target, bottle placement, the
    commanded swing (its digest), the planned and the measured release, the
    outcome, success and failure reason (to 1e-9); only timings and the
    worker differ. With the packaged planner settings the swing NLP stops
    at a 2 s CPU-time cap, so on a loaded machine the same throw can be
    planned differently run to run, on either engine (bench/results/
    dask_throughput.json: 7 of 16 plans differed between two runs at load
    ~10, 2 outcomes with them). This test lifts that cap (--planner-config),
    so the plans are the NLP's converged ones and any difference is the
    engine's."""
    cluster, client = dask_cluster
    cfg = tmp_path / 'planner.yaml'
    cfg.write_text('throw:\n  swing_max_cpu_time_s: 60.0\n  max_plan_time_s: 900.0\n')
    pool, pool_summary, _ = _campaign(tmp_path, 'pool', '--planner-config', str(cfg))
    dask, dask_summary, err = _campaign(tmp_path, 'dask', '--planner-config', str(cfg),
                                       '--engine', 'dask', '--scheduler', cluster.scheduler_address)
    assert '2/2' in err                           # the progress bar got both throws
    assert pool_summary['engine'] == 'pool' and dask_summary['engine'] == 'dask'
    assert dask_summary['scheduler'] == cluster.scheduler_address
    assert [r['index'] for r in pool] == [r['index'] for r in dask] == [0, 1]
    assert [r['seed'] for r in pool] == [r['seed'] for r in dask]
    dask_pids = set(worker_pids(cluster).values())
    for p, d in zip(pool, dask):
        assert set(p) == set(d), set(p) ^ set(d)  # the same record layout
        assert p['plan_digest'] and p['outcome'] and p['placement']
        # the grasp as planned: the packaged top-down cap grasp, TCP 10 mm below the cap top
        assert p['grasp']['tcp_height_m'] == pytest.approx(0.18, abs=1e-9)
        assert abs(p['grasp']['tilt_deg']) < 1e-6
        assert _stable(p) == _stable(d), (_stable(p), _stable(d))
        assert d['worker']['pid'] in dask_pids and p['worker']['pid'] not in dask_pids
        assert p['sim_time_s'] > 1.0 and d['sim_time_s'] > 1.0


class Killer(threading.Thread):
    """Kills, by PID, the worker running throw A (first try), then the one
    running another throw B (first try), then the one running B's retry."""

    def __init__(self, cluster, client):
        super().__init__(daemon=True)
        self.cluster, self.client = cluster, client
        self.stop = threading.Event()
        self.killed = []          # (index, attempt, pid)
        self.error = None

    def run(self):
        try:
            self._run()
        except Exception as e:  # noqa: BLE001 - reported by the test
            self.error = e

    def _run(self):
        first_seen = {}
        while not self.stop.is_set() and len(self.killed) < 3:
            now = time.monotonic()
            pids = worker_pids(self.cluster)
            for addr, keys in self.client.processing().items():
                for key in keys:
                    first_seen.setdefault(key, now)
                    m = KEY_RE.match(key)
                    if m is None or now - first_seen[key] < KILL_AFTER_S or addr not in pids:
                        continue
                    index, attempt = int(m.group(1)), int(m.group(2))
                    done = [(k[0], k[1]) for k in self.killed]
                    a = done[0][0] if done else None
                    want = ((not done and attempt == 0) or
                            (len(done) == 1 and attempt == 0 and index != a) or
                            (len(done) == 2 and (index, attempt) == (done[1][0], 1)))
                    if want:
                        os.kill(pids[addr], 9)
                        self.killed.append((index, attempt, pids[addr]))
                        break
            time.sleep(0.1)


def test_killed_worker_costs_only_its_throw(dask_cluster):
    """Kill Dask worker processes mid-campaign: throw A's worker once (A is
    retried and recorded with its real outcome), throw B's worker twice (B is
    recorded as 'worker died'); the campaign finishes with every other throw
    recorded, and the nanny brings the workers back."""
    cluster, client = dask_cluster
    wait_for_workers(client, 2)
    rng = np.random.default_rng(11)
    tasks = [engines.ThrowTask(i, 1100 + i, tuple(campaign.sample_target(rng, REGION).tolist())) for i in range(3)]
    killer = Killer(cluster, client)
    streamed = []
    t0 = time.monotonic()
    killer.start()
    try:
        records = engines.run_dask(tasks, engines.WorkerSetup(), streamed.append, client=client, max_retries=1)
    finally:
        killer.stop.set()
        killer.join(5)
    assert killer.error is None, killer.error
    print(f'campaign of 3 throws with {len(killer.killed)} worker kills: {time.monotonic() - t0:.1f} s; '
          f'killed {killer.killed}')
    assert len(killer.killed) == 3, killer.killed
    (a, _, pid_a), (b, _, pid_b0), (b1, attempt_b1, pid_b1) = killer.killed
    assert a != b and b1 == b and attempt_b1 == 1
    assert len({pid_a, pid_b0, pid_b1}) == 3
    for pid in (pid_a, pid_b0, pid_b1):
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    assert sorted(r["index"] for r in streamed) == [0, 1, 2]      # streamed once each
    assert [r["index"] for r in records] == [0, 1, 2]
    by = {r['index']: r for r in records}
    # A: retried once, then a real throw on a live worker
    assert by[a]['worker_deaths'] == 1
    assert by[a]['phase'] in PHASES and by[a]['sim_time_s'] > 1.0
    assert by[a]['worker']['pid'] not in (pid_a, pid_b0, pid_b1)
    # B: its worker died on the first try and on the retry
    assert by[b]['success'] is False and by[b]['phase'] == 'worker_died'
    assert by[b]['failure_reason'] == engines.WORKER_DIED and by[b]['worker_deaths'] == 2
    assert by[b]['target'] == list(tasks[b].target) and by[b]['seed'] == tasks[b].seed
    for i in set(by) - {a, b}:
        assert 'worker_deaths' not in by[i]
        assert by[i]['phase'] in PHASES and by[i]['sim_time_s'] > 1.0
        assert isinstance(by[i]['success'], bool) and (by[i]['success'] or by[i]['failure_reason'])
    summary = campaign.summarize(records)
    assert summary["throws"] == 3 and summary['failure_reasons'].get(engines.WORKER_DIED) == 1
    # the nanny restarted the killed workers, still on loopback only
    assert_loopback_only(cluster, client)

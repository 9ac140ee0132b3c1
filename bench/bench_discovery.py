#!/usr/bin/env python3
"""Discovery benchmark: how long a new client (a fresh process, like the `ros2`
command or a restarted executive) needs to see a service on the shared-memory
transport, with and without the project's Fast DDS profile
(scripts/fastdds_profile.xml, set by scripts/env.sh), idle and with the
machine loaded.

Set-up per condition: a private ROS_DOMAIN_ID, the service node
(tests/nodes/echo_service.py), `--peers` other nodes (tests/nodes/talker.py:
more participants to discover, as in the real stack), and for "loaded"
`--burners` busy-loop processes (one per core by default) plus the peers'
traffic. Each trial starts a new Python process that imports rclpy, then
measures "create" (rclpy.init() and create_node: the participant) and
"discover" (create_client to Client.wait_for_service() returning), and their
sum "total"; a trial that does not see the service within `--timeout` s
counts as a miss. The machine is shared with other jobs: "idle" means no
burners of this script, not an idle machine (the JSON records the load average).

Usage: python bench/bench_discovery.py [--trials 20] [--peers 3] [--burners 2]
Prints a table and writes bench/results/discovery.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = os.path.join(ROOT, 'tests', 'nodes')
PROFILE = os.path.join(ROOT, 'scripts', 'fastdds_profile.xml')
SERVICE = '/test/plan_release'
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def client(timeout_s: float) -> None:
    """One trial (run in its own process): print the seconds from rclpy.init
    to wait_for_service returning, or -1 on a miss."""
    import rclpy
    from bottleflip_interfaces.srv import PlanRelease
    t0 = time.perf_counter()
    rclpy.init()
    node = rclpy.create_node(f'discovery_client_{os.getpid()}', start_parameter_services=False)
    t1 = time.perf_counter()
    cli = node.create_client(PlanRelease, SERVICE)
    ok = cli.wait_for_service(timeout_sec=timeout_s)
    t2 = time.perf_counter()
    print(json.dumps({'seconds': t2 - t0 if ok else -1.0, 'create_s': t1 - t0, 'discover_s': t2 - t1 if ok else -1.0}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def _burn() -> None:
    try:
        while True:
            pass
    except KeyboardInterrupt:
        pass


def run_condition(profile: bool, loaded: bool, args, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), FASTDDS_BUILTIN_TRANSPORTS='SHM', PYTHONUNBUFFERED='1')
    for v in PROFILE_VARS:
        env.pop(v, None)
        if profile:
            env[v] = PROFILE
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, os.path.join(NODES, 'echo_service.py')], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        for i in range(args.peers):
            procs.append(subprocess.Popen([sys.executable, os.path.join(NODES, 'talker.py'), '--ros-args',
                                           '-r', f'__node:=peer_{i}', '-r', f'/test/pose:=/test/pose_{i}'],
                                          env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          start_new_session=True))
        if loaded:
            for _ in range(args.burners):
                procs.append(subprocess.Popen([sys.executable, __file__, '--burn'], start_new_session=True))
        # Let the server and peers come up and see each other (not part of a trial).
        warm = subprocess.run([sys.executable, __file__, '--client', '60'], env=env, capture_output=True,
                              text=True, timeout=120)
        if json.loads(warm.stdout.strip().splitlines()[-1])['seconds'] < 0:
            raise RuntimeError('the service never appeared')
        times, create, discover, misses = [], [], [], 0
        for _ in range(args.trials):
            r = subprocess.run([sys.executable, __file__, '--client', str(args.timeout)], env=env,
                               capture_output=True, text=True, timeout=args.timeout + 60)
            d = json.loads(r.stdout.strip().splitlines()[-1])
            if d['seconds'] < 0:
                misses += 1
            else:
                times.append(d['seconds'])
                create.append(d['create_s'])
                discover.append(d['discover_s'])
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, 2)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                p.wait()
    return {'profile': profile, 'loaded': loaded, 'trials': args.trials, 'misses': misses,
            'total': _stats(times), 'create': _stats(create), 'discover': _stats(discover)}


def _stats(values) -> dict:
    """median / p90 / max / min (s) and the sorted values."""
    v = sorted(values)
    if not v:
        return {'median_s': float('nan'), 'p90_s': float('nan'), 'max_s': float('nan'), 'min_s': float('nan'),
                'values_s': []}
    return {'median_s': statistics.median(v), 'p90_s': v[min(len(v) - 1, int(round(0.9 * (len(v) - 1))))],
            'max_s': v[-1], 'min_s': v[0], 'values_s': [round(t, 4) for t in v]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--trials', type=int, default=20)
    ap.add_argument('--peers', type=int, default=3, help='extra participants (talker nodes)')
    ap.add_argument('--burners', type=int, default=os.cpu_count() or 2, help='busy-loop processes when loaded')
    ap.add_argument('--timeout', type=float, default=15.0, help='a trial longer than this is a miss, s')
    ap.add_argument('--conditions', default='off-idle,on-idle,off-loaded,on-loaded')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'discovery.json'))
    ap.add_argument('--client', type=float, help=argparse.SUPPRESS)
    ap.add_argument('--burn', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.burn:
        _burn()
    if args.client is not None:
        client(args.client)
        return
    rows = []
    for i, cond in enumerate(args.conditions.split(',')):
        prof, load = cond.split('-')
        rows.append(run_condition(prof == 'on', load == 'loaded', args, 150 + (os.getpid() + i) % 70))
    print(f'{"profile":8} {"load":7} {"part":9} {"median s":>9} {"p90 s":>7} {"max s":>7} {"misses":>7}')
    for r in rows:
        for part in ('total', 'create', 'discover'):
            st = r[part]
            print(f'{"on" if r["profile"] else "off":8} {"loaded" if r["loaded"] else "idle":7} {part:9} '
                  f'{st["median_s"]:9.3f} {st["p90_s"]:7.3f} {st["max_s"]:7.3f} {r["misses"]:>4}/{r["trials"]}')
    out = {'what': 'seconds, in a new process, from rclpy.init() to Client.wait_for_service() returning '
                   '(total) = participant and node creation (create) + from the client\'s creation to '
                   'wait_for_service returning (discover); SHM transport only',
           'profile_file': os.path.relpath(PROFILE, ROOT),
           'peers': args.peers, 'burners_when_loaded': args.burners, 'cpu_count': os.cpu_count(),
           'timeout_s': args.timeout, 'machine': platform.platform(), 'loadavg_at_end': os.getloadavg(),
           'command': 'python bench/bench_discovery.py ' + ' '.join(sys.argv[1:]), 'conditions': rows}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1)
    print(f'wrote {os.path.relpath(args.out, ROOT)}')


if __name__ == '__main__':
    main()

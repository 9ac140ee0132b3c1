#!/usr/bin/env python3
"""How fast does a ROS node notice that another node's process was killed?

    python bench/bench_death_detection.py [--runs 3]    # writes bench/results/death_detection.json
    FASTRTPS_DEFAULT_PROFILES_FILE= FASTDDS_DEFAULT_PROFILES_FILE= \
        python bench/bench_death_detection.py --out death_detection_default_lease.json   # Fast DDS defaults

A victim process (a node with a liveliness-only publisher as in
bottleflip_core/liveliness.py, lease LEASE_S, plus a plain publisher) is
started on a private domain (SHM transport), optionally with its Python
thread busy in a loop, then killed with SIGKILL. The watcher measures, from
the kill, when (a) the liveliness-changed event reports no live writer, (b)
get_node_names() stops listing it, (c) count_publishers() of its plain topic
drops to 0 (service_is_ready() rests on the same graph as (b) and (c)).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _alive_qos():
    from rclpy.duration import Duration
    from rclpy.qos import LivelinessPolicy, QoSProfile

    from bottleflip_core.liveliness import LEASE_S
    return QoSProfile(depth=1, liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Duration(seconds=LEASE_S))


def victim(busy: bool):
    import rclpy
    from std_msgs.msg import Empty
    rclpy.init()
    n = rclpy.create_node('death_victim')
    n.create_publisher(Empty, 'victim/alive', _alive_qos())
    n.create_publisher(Empty, 'victim/plain', 10)
    if busy:
        while True:       # the Python thread never returns to the executor
            sum(range(10 ** 7))
    rclpy.spin(n)


def measure(busy: bool, settle_s: float = 4.0, limit_s: float = 40.0) -> dict:
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from std_msgs.msg import Empty
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('death_watcher', context=ctx)
    st = {'alive': 0, 't_lost': None, 't_kill': None}

    def on_liv(info):
        st['alive'] = info.alive_count
        if info.alive_count == 0 and st['t_kill'] is not None and st['t_lost'] is None:
            st['t_lost'] = time.monotonic()
    n.create_subscription(Empty, 'victim/alive', lambda _m: None, _alive_qos(),
                          event_callbacks=SubscriptionEventCallbacks(liveliness=on_liv))
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(n)
    p = subprocess.Popen([sys.executable, __file__, '--victim'] + (['--busy'] if busy else []))
    try:
        end = time.monotonic() + 60
        while ('death_victim' not in n.get_node_names() or st['alive'] == 0) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + settle_s
        false_losses = 0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
            false_losses += st['alive'] == 0
        st['t_kill'] = tk = time.monotonic()
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        seen = {}
        while time.monotonic() - tk < limit_s and len(seen) < 3:
            ex.spin_once(timeout_sec=0.02)
            t = time.monotonic() - tk
            if 'node_names' not in seen and 'death_victim' not in n.get_node_names():
                seen['node_names'] = t
            if 'count_publishers' not in seen and n.count_publishers('victim/plain') == 0:
                seen['count_publishers'] = t
            if 'liveliness' not in seen and st['t_lost'] is not None:
                seen['liveliness'] = st['t_lost'] - tk
        return {'busy': busy, 'false_losses_before_kill': false_losses, **seen}
    finally:
        if p.poll() is None:
            p.kill()
        n.destroy_node()
        rclpy.shutdown(context=ctx)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--out', default='death_detection.json', help='file name under bench/results/')
    ap.add_argument('--victim', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--busy', action='store_true', help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.victim:
        return victim(a.busy)
    from bottleflip_core.liveliness import LEASE_S
    os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'SHM')
    runs = [measure(busy=(i % 2 == 1)) for i in range(a.runs)]
    summary = {k: {'min': min(r[k] for r in runs), 'max': max(r[k] for r in runs),
                   'median': statistics.median(r[k] for r in runs)}
               for k in ('liveliness', 'node_names', 'count_publishers') if all(k in r for r in runs)}
    res = {'lease_s': LEASE_S, 'transport': os.environ.get('FASTDDS_BUILTIN_TRANSPORTS'),
           'fastdds_profile': os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', ''),
           'ros_domain_id': os.environ.get('ROS_DOMAIN_ID'), 'runs': runs, 'seconds_after_kill': summary,
           'load_average': os.getloadavg(), 'date_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    out = os.path.join(ROOT, 'bench', 'results', a.out)
    with open(out, 'w') as f:
        json.dump(res, f, indent=1)
    print(f'killed node noticed after (s, min/median/max over {a.runs} runs, lease {LEASE_S} s):')
    for k, v in summary.items():
        print(f'  {k:<17} {v["min"]:6.2f} {v["median"]:6.2f} {v["max"]:6.2f}')
    print(f'written {os.path.relpath(out, ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Probe of bottleflip_core.ros_executor (tests/test_ros_executor.py, bench/bench_executor.py).

One node: a timer publishing std_msgs/Int32 at --rate Hz, a subscription
counting what arrives, and (with --block S) one callback that blocks for S
seconds in a reentrant group, as the executive's /throw callback does. After
--seconds it prints one JSON line: published, received, duplicates, received
while the blocking callback ran, and the process CPU time used.
Usage: executor_probe.py steady|stock [--rate HZ] [--seconds S] [--block S]
"""
import argparse
import json
import os
import threading
import time

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32

from bottleflip_core.ros_executor import SteadyMultiThreadedExecutor


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('kind', choices=('steady', 'stock'))
    ap.add_argument('--rate', type=float, default=350.0)
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--block', type=float, default=0.0)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node(f'executor_probe_{os.getpid()}')
    cb = ReentrantCallbackGroup()
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Int32, 'probe', qos)
    seen, state = [], {'n': 0, 'blocking': False, 'during_block': 0, 'block_done': False}
    lock = threading.Lock()

    def on_msg(m):
        with lock:
            seen.append(m.data)
            if state['blocking']:
                state['during_block'] += 1

    def tick():
        if state['n'] < int(a.rate * a.seconds):
            pub.publish(Int32(data=state['n']))
            state['n'] += 1

    def block():
        blocker.cancel()
        state['blocking'] = True
        time.sleep(a.block)
        state['blocking'] = False
        state['block_done'] = True

    node.create_subscription(Int32, 'probe', on_msg, qos, callback_group=cb)
    node.create_timer(1.0 / a.rate, tick, callback_group=cb)
    blocker = node.create_timer(0.5, block, callback_group=cb) if a.block > 0 else None
    ex = (SteadyMultiThreadedExecutor if a.kind == 'steady' else MultiThreadedExecutor)(num_threads=4)
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    cpu0, t0 = time.process_time(), time.monotonic()
    th.start()
    time.sleep(a.seconds + 1.0)
    cpu = time.process_time() - cpu0
    wall = time.monotonic() - t0
    with lock:
        out = {'kind': a.kind, 'rate_hz': a.rate, 'published': state['n'], 'received': len(seen),
               'duplicates': len(seen) - len(set(seen)), 'in_order': seen == sorted(seen),
               'received_while_blocked': state['during_block'], 'block_done': state['block_done'],
               'cpu_s': round(cpu, 3), 'wall_s': round(wall, 3), 'cpu_fraction': round(cpu / wall, 4)}
    print(json.dumps(out), flush=True)
    ex.shutdown(timeout_sec=2.0)
    th.join(2.0)
    node.destroy_node()
    rclpy.try_shutdown()
    os._exit(0)   # the stock executor's pool threads can abort a normal interpreter exit


if __name__ == '__main__':
    main()

"""Wait until nodes are *warm and answering*, not merely listed (or time out).

    python scripts/ros2cli_lite/wait_ready.py --timeout 120 \\
        --alive planner --service /plan_throw --topic /clock \\
        --call /plan_throw bottleflip_interfaces/srv/PlanThrow "{target: {header: {frame_id: world}, ...}}"

Checks, in this order, each until it holds:
  --alive NAME     the node's liveliness topic (bottleflip_core.liveliness,
                   /NAME/alive) has a live writer: the process runs and has
                   finished its start-up (the planner: after its warm-up);
  --service NAME   a *server* of the service exists (a listed service may be
                   only a client's, or a dead node's for 20 s);
  --topic NAME     a message arrives on the topic (a dead publisher stays in
                   the graph for 20 s, it sends nothing);
  --call NAME TYPE YAML   a real request is answered (any answer; a refusal is
                   printed). Sent again every --retry-s s while unanswered.
--pid PID: fail at once if that process has exited. Exit 0 when all hold, 1 on
timeout or a dead process (printing what is missing).
"""
import argparse
import os
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import LivelinessPolicy, QoSProfile, qos_profile_sensor_data

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros2_lite import CliError, import_type, parse_yaml_values, set_fields  # noqa: E402


def _exited(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


class Waiter:
    def __init__(self, a):
        self.a = a
        self.node = rclpy.create_node(f'_ros2cli_lite_wait_ready_{os.getpid()}', start_parameter_services=False)
        self.t0 = time.monotonic()
        self.alive = {}        # name -> alive writer count
        self.got = set()       # topics with a message received
        self.subs = {}
        self.calls = {}        # name -> [client, request, futures, last sent]
        self.answered = {}

    def log(self, text):
        if not self.a.quiet:
            print(f'[wait_ready] {text} ({time.monotonic() - self.t0:.1f} s)', flush=True)

    def watch_alive(self, name):
        from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
        from std_msgs.msg import Empty
        topic = '/' + ALIVE_TOPICS.get(name, f'{name}/alive')
        qos = QoSProfile(depth=1, liveliness=LivelinessPolicy.AUTOMATIC,
                         liveliness_lease_duration=Duration(seconds=LEASE_S))
        self.alive[name] = 0

        def on_change(info, n=name):
            self.alive[n] = info.alive_count
        self.node.create_subscription(Empty, topic, lambda _m: None, qos,
                                      event_callbacks=SubscriptionEventCallbacks(liveliness=on_change))

    def missing(self):
        miss = [f'/{n}/alive' for n, c in self.alive.items() if c == 0]
        if miss:
            return miss
        miss = [s for s in self.a.service if self.node.count_services(s) == 0]
        if miss:
            return miss
        for t in self.a.topic:
            if t in self.got or t in self.subs:
                continue
            types = dict(self.node.get_topic_names_and_types()).get(t)
            if types and self.node.count_publishers(t):
                cls = import_type(types[0])
                # best effort + volatile: compatible with every publisher's QoS
                self.subs[t] = self.node.create_subscription(cls, t, lambda _m, t=t: self._got(t),
                                                             qos_profile_sensor_data)
        miss = [t for t in self.a.topic if t not in self.got]
        if miss:
            return miss
        now = time.monotonic()
        for name, typ, values in self.a.call:
            if name in self.answered:
                continue
            c = self.calls.get(name)
            if c is None:
                cls = import_type(typ, 'srv')
                c = self.calls[name] = [self.node.create_client(cls, name),
                                        set_fields(cls.Request(), parse_yaml_values(values)), [], -1e9]
            for fut in c[2]:
                if fut.done():
                    self.answered[name] = fut.result()
                    r = fut.result()
                    ok = getattr(r, 'success', None)
                    msg = getattr(r, 'message', '')
                    self.log(f'{name} answered' + ('' if ok is None else f' (success {ok}: {msg})'))
            if name not in self.answered and now - c[3] > self.a.retry_s and c[0].service_is_ready():
                c[2].append(c[0].call_async(c[1]))
                c[3] = now
        return [f'{n} (answer)' for n, _, _ in self.a.call if n not in self.answered]

    def _got(self, topic):
        if topic not in self.got:
            self.got.add(topic)
            self.log(f'{topic}: message received')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--alive', action='append', default=[])
    ap.add_argument('--service', action='append', default=[])
    ap.add_argument('--topic', action='append', default=[])
    ap.add_argument('--call', nargs=3, action='append', default=[], metavar=('NAME', 'TYPE', 'YAML'))
    ap.add_argument('--retry-s', type=float, default=30.0, help='re-send an unanswered --call after this, s')
    ap.add_argument('--timeout', type=float, default=120.0)
    ap.add_argument('--pid', type=int, action='append', default=[],
                    help='fail at once if one of these processes has exited')
    ap.add_argument('--quiet', action='store_true')
    a = ap.parse_args()
    rclpy.init()
    w = None
    try:
        w = Waiter(a)
        for name in a.alive:
            w.watch_alive(name)
        end = time.monotonic() + a.timeout
        missing = ['(nothing checked yet)']
        while time.monotonic() < end:
            rclpy.spin_once(w.node, timeout_sec=0.1)
            missing = w.missing()
            if not missing:
                return 0
            dead = [p for p in a.pid if _exited(p)]
            if dead:
                print(f'process {dead[0]} exited before it was ready (missing: {", ".join(missing)})',
                      file=sys.stderr)
                return 1
        print(f'not ready after {a.timeout:.0f} s, missing: {", ".join(missing)}', file=sys.stderr)
        return 1
    except CliError as e:
        print(f'wait_ready: {e}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        if w is not None:
            w.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())

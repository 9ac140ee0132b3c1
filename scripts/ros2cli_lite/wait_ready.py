"""Wait until the given services exist and topics have publishers (or time out).

    python scripts/ros2cli_lite/wait_ready.py --service /throw --topic /clock --timeout 120
Exit 0 when all are there, 1 on timeout (printing what is missing).
"""
import argparse
import sys
import time

import rclpy


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--service', action='append', default=[])
    ap.add_argument('--topic', action='append', default=[])
    ap.add_argument('--timeout', type=float, default=120.0)
    ap.add_argument('--pid', type=int, action='append', default=[],
                    help='fail at once if one of these processes has exited')
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('_ros2cli_lite_wait_ready', start_parameter_services=False)
    end = time.monotonic() + a.timeout
    missing = []
    try:
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.2)
            services = {n for n, _ in node.get_service_names_and_types()}
            missing = [s for s in a.service if s not in services]
            missing += [t for t in a.topic if node.count_publishers(t) == 0]
            if not missing:
                return 0
            for pid in a.pid:
                try:
                    with open(f'/proc/{pid}/stat') as f:
                        if f.read().split()[2] == 'Z':
                            raise FileNotFoundError
                except FileNotFoundError:
                    print(f'process {pid} exited before the system was ready', file=sys.stderr)
                    return 1
        print(f'not ready after {a.timeout:.0f} s, missing: {", ".join(missing)}', file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())

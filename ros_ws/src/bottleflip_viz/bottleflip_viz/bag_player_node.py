"""`ros2 run bottleflip_viz bag info|play BAG.mcap`: what a throw bag holds,
and playing it back.

info: per topic its type, message count and first/last sim time (like
`ros2 bag info`). play: publishes every message on its topic at the pace of
its log times (x --rate), serialized as recorded, /clock included, so RViz,
Foxglove, the viz node (and its browser view) see the throw again.
"""
from __future__ import annotations

import argparse
import sys
import time

from bottleflip_viz.bag_file import format_summary, summarize


def play(path: str, rate: float, topics=None, delay_s: float = 0.0, loop: bool = False) -> int:
    """Publish the bag's messages (all, or those on `topics`) at `rate` x the
    pace of their log times, after `delay_s` wall seconds (for subscribers to
    connect, like `ros2 bag play --delay`); `loop` plays it again and again
    until Ctrl-C."""
    import rclpy
    from mcap.reader import make_reader
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from bottleflip_viz.recorder_node import QOS, TOPICS, get_message
    from rclpy.signals import SignalHandlerOptions

    from bottleflip_core.signals import keyboard_interrupt_on_sigint
    # Ctrl-C is Python's KeyboardInterrupt only: rclpy's own handler would shut the context
    # down first, and a publish racing it failed with "publisher's context is invalid".
    keyboard_interrupt_on_sigint()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bottleflip_bag_player')
    kinds = {node.resolve_topic_name(t): k for t, (_, k) in TOPICS.items()}
    n, t_start = 0, time.monotonic()
    try:
        with open(path, 'rb') as f:
            reader = make_reader(f)
            summ = reader.get_summary()
            pubs = {}
            for ch in summ.channels.values():
                if topics and ch.topic not in topics:
                    continue
                qos = QOS.get(kinds.get(ch.topic), QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
                pubs[ch.topic] = node.create_publisher(get_message(summ.schemas[ch.schema_id].name), ch.topic, qos)
            if topics and not pubs:
                raise ValueError(f'none of the topics {list(topics)} is in the bag')
            time.sleep(max(0.0, delay_s))
            t_start = time.monotonic()
            while True:
                t0_bag, t0_wall = None, time.monotonic()
                for _schema, ch, msg in reader.iter_messages(topics=list(pubs), log_time_order=True):
                    if t0_bag is None:
                        t0_bag = msg.log_time
                    wait = t0_wall + (msg.log_time - t0_bag) * 1e-9 / rate - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                    pubs[ch.topic].publish(msg.data)   # serialized bytes, as recorded
                    n += 1
                if not loop:
                    break
                time.sleep(0.2)
        time.sleep(0.5)   # reliable messages still in flight reach their subscribers
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'played {n} messages on {len(pubs)} topics in {time.monotonic() - t_start:.1f} s', flush=True)
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(prog='bag', description='throw bags (MCAP): info, play')
    sub = p.add_subparsers(dest='cmd', required=True)
    sub.add_parser('info').add_argument('bag')
    t = sub.add_parser('play')
    t.add_argument('bag')
    t.add_argument('--rate', type=float, default=1.0, help='playback speed (sim time per wall time)')
    t.add_argument('--topics', nargs='+', default=None)
    t.add_argument('--delay', type=float, default=0.0, help='wall seconds to wait before playing')
    t.add_argument('--loop', action='store_true', help='play again and again until Ctrl-C')
    a = p.parse_args(argv)
    try:
        if a.cmd == 'info':
            print(format_summary(summarize(a.bag)))
            return 0
        if not a.rate > 0:
            print(f'bag: error: --rate {a.rate}: must be > 0', file=sys.stderr)
            return 2
        return play(a.bag, a.rate, a.topics, a.delay, a.loop)
    except (OSError, ValueError) as e:
        print(f'bag: error: {a.bag}: {e}', file=sys.stderr)
        return 1
    except Exception as e:  # noqa: BLE001 - a corrupt file from the mcap reader
        print(f'bag: error: {a.bag}: not a readable MCAP bag ({type(e).__name__}: {e})', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""Cost of watching and recording a throw, per update (wall time on this machine).

1. SceneContent.shapes() (Pinocchio FK of the 9-dof robot + all bodies, with a
   60-point swing, a 40-point arc and a 300-point trace).
2. The same shapes as a visualization_msgs/MarkerArray (viz_node.shape_to_marker)
   and its CDR serialisation (what goes on /viz/markers).
3. BrowserView.update (viser on 127.0.0.1, no browser connected): solids only
   moved, lines redrawn.
4. BagWriter: 320x240 RGB images (CDR) per second, zstd chunks.

Prints a table, writes bench/results/viz.json.
Run: source scripts/env.sh && python bench/bench_viz.py [N=200]
"""
import json
import os
import socket
import sys
import tempfile
import time

import numpy as np

from bottleflip_core.release_state import ReleaseState
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_viz.bag_file import BagWriter
from bottleflip_viz.browser_view import BrowserView
from bottleflip_viz.scene_content import SceneContent, translation
from bottleflip_viz.viz_node import shape_to_marker

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def timed(fn, n):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return np.array(ts) * 1e3


def main(n=200):
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image
    from visualization_msgs.msg import MarkerArray
    sc = load_scenario()
    scene = SceneContent(sc)
    q0 = np.array(sc.robot.home_q)
    scene.set_planned_swing(np.linspace(q0, q0 + 0.4, 150))
    scene.set_planned_release(ReleaseState(X_WB=np.eye(4), w_WB=np.zeros(3), v_WBcm=np.array([3.0, 0.3, 2.5]),
                                           p_WBcm=np.array([0.6, 0.0, 0.9]), flight_time=0.9))
    scene.set_phase('swing')
    for x in np.linspace(0.6, 2.1, 300):
        scene.set_bottle_pose(translation([x, 0.3 * x, 0.5]))
    rng = np.random.default_rng(0)

    def move():
        scene.set_joint_state(ARM_JOINT_NAMES, q0 + rng.normal(0, 0.1, 7))

    rows = {}
    rows['scene shapes'] = timed(lambda: (move(), scene.shapes()), n)
    shapes = scene.shapes()

    def markers():
        arr = MarkerArray(markers=[shape_to_marker(s, i, Time(), 'world') for i, s in enumerate(shapes)])
        return serialize_message(arr)
    rows['MarkerArray + CDR'] = timed(markers, n)
    marker_bytes = len(markers())
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    view = BrowserView(port)
    try:
        view.update(shapes)
        rows['browser update (moved)'] = timed(lambda: (move(), view.update(scene.shapes())), n)
    finally:
        view.close()
    img = Image(height=240, width=320, encoding='rgb8', step=960,
                data=rng.integers(0, 255, 240 * 960, dtype=np.uint8).tobytes())
    img_bytes = serialize_message(img)
    with tempfile.TemporaryDirectory() as d:
        w = BagWriter(os.path.join(d, 'b.mcap'))
        w.add_topic('/camera/color/image_raw', 'sensor_msgs/msg/Image')
        t0 = time.perf_counter()
        for i in range(n):
            w.write('/camera/color/image_raw', i * 10 ** 8, img_bytes)
        w.close()
        bag_s = time.perf_counter() - t0
    print(f'{"step":28s} {"median ms":>10s} {"p95 ms":>8s}')
    out = {'n': n, 'shapes': len(shapes), 'marker_array_bytes': marker_bytes}
    for k, v in rows.items():
        print(f'{k:28s} {np.median(v):10.2f} {np.percentile(v, 95):8.2f}')
        out[k] = {'median_ms': float(np.median(v)), 'p95_ms': float(np.percentile(v, 95))}
    out['bag_images_per_s'] = n / bag_s
    print(f'{len(shapes)} shapes, MarkerArray {marker_bytes / 1e3:.1f} kB; bag: {n / bag_s:.0f} images/s '
          f'(320x240 rgb8, zstd)')
    os.makedirs(os.path.join(ROOT, 'bench', 'results'), exist_ok=True)
    with open(os.path.join(ROOT, 'bench', 'results', 'viz.json'), 'w') as f:
        json.dump(out, f, indent=2)


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)

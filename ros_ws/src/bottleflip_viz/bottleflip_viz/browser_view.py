"""A live 3-D view of the throw in a web browser, served by viser on loopback.

BrowserView.update(shapes) draws the scene_content shapes: solids are moved
in place when only their pose changed, lines and labels are redrawn when
their points or text change, and shapes no longer in the scene are removed.
The server listens on 127.0.0.1 only (viser's default is every interface).
No ROS import.
"""
from __future__ import annotations

import threading

import numpy as np

from bottleflip_core.rotations import quat_from_R
from bottleflip_viz.scene_content import Shape

LOOPBACK = '127.0.0.1'


def _rgb255(rgba) -> tuple:
    return tuple(int(round(255 * c)) for c in rgba[:3])


class BrowserView:
    """The viser server and the scene nodes it holds (one per Shape name)."""

    def __init__(self, port: int = 8080, host: str = LOOPBACK, on_connect=None):
        """port: TCP port on 127.0.0.1; on_connect(client_id, n_clients) is
        called when a browser connects."""
        if host not in (LOOPBACK, 'localhost'):
            raise ValueError(f'viewer host {host!r}: the viewer listens on loopback only (127.0.0.1)')
        import viser
        self.server = viser.ViserServer(host=LOOPBACK, port=int(port), label='bottleflip', verbose=False)
        self.port = int(self.server.get_port())
        self.server.scene.set_up_direction('+z')
        self.server.scene.add_grid('floor_grid', width=6.0, height=6.0, cell_size=0.25, position=(1.2, 0.0, -0.75))
        cam = self.server.initial_camera
        cam.position = (1.1, -3.2, 1.6)
        cam.look_at = (1.2, 0.1, 0.0)
        if on_connect is not None:
            self.server.on_client_connect(lambda c: on_connect(c.client_id, self.client_count()))
        self._nodes: dict = {}     # name -> (handle, key of what was drawn)
        self._lock = threading.Lock()
        self.updates = 0

    @property
    def url(self) -> str:
        return f'http://{LOOPBACK}:{self.port}/'

    def client_count(self) -> int:
        return len(self.server.get_clients())

    def node_names(self) -> set:
        with self._lock:
            return set(self._nodes)

    def update(self, shapes: list[Shape]) -> None:
        """Make the browser scene show exactly `shapes` (W frame, m)."""
        with self._lock, self.server.atomic():
            seen = set()
            for s in shapes:
                seen.add(s.name)
                self._draw(s)
            for name in set(self._nodes) - seen:
                self._nodes.pop(name)[0].remove()
            self.updates += 1

    def _draw(self, s: Shape) -> None:
        sc = self.server.scene
        pos = tuple(float(v) for v in s.X_W[:3, 3])
        x, y, z, w = (float(v) for v in quat_from_R(s.X_W[:3, :3]))   # xyzw -> viser's wxyz
        wxyz = (w, x, y, z)
        solid = s.kind in ('box', 'cylinder', 'sphere')
        if solid:
            key = (s.kind, tuple(np.round(s.size, 6)), tuple(s.rgba))
        elif s.kind == 'text':
            key = (s.kind, s.text, tuple(s.rgba), pos)
        else:
            key = (s.kind, s.points.shape, float(np.round(np.asarray(s.points).sum(), 6)), tuple(s.rgba))
        old = self._nodes.get(s.name)
        if old is not None and old[1] == key:
            if solid:
                old[0].position, old[0].wxyz = pos, wxyz
            return
        if old is not None:
            old[0].remove()
        name, rgb = s.name, _rgb255(s.rgba)
        if s.kind == 'box':
            h = sc.add_box(name, color=rgb, dimensions=tuple(s.size), position=pos, wxyz=wxyz)
        elif s.kind == 'cylinder':
            h = sc.add_cylinder(name, radius=s.size[0] / 2, height=s.size[2], color=rgb, position=pos, wxyz=wxyz)
        elif s.kind == 'sphere':
            h = sc.add_icosphere(name, radius=s.size[0] / 2, color=rgb, subdivisions=2, position=pos, wxyz=wxyz)
        elif s.kind in ('line_strip', 'line_list'):
            p = np.asarray(s.points, float)
            seg = np.stack([p[:-1], p[1:]], axis=1) if s.kind == 'line_strip' else p.reshape(-1, 2, 3)
            h = sc.add_line_segments(name, points=seg.astype(np.float32), colors=rgb,
                                     thickness=max(float(s.size[0]), 0.002), thickness_units='world')
        elif s.kind == 'points':
            p = np.asarray(s.points, np.float32)
            h = sc.add_point_cloud(name, points=p, colors=rgb, point_size=float(s.size[0]))
        elif s.kind == 'text':
            h = sc.add_label(name, s.text, position=pos, font_screen_scale=1.2, anchor='bottom-center')
        else:
            raise ValueError(f'shape {s.name}: unknown kind {s.kind!r}')
        self._nodes[s.name] = (h, key)

    def close(self) -> None:
        self.server.stop()

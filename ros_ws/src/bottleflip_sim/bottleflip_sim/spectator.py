"""A spectator camera that records a throw as a GIF/MP4 (no ROS).

It renders the world from a fixed viewpoint every `1/fps` s of sim time via
World.step_hooks; it only watches (reads the scene), never changes it.
"""
from __future__ import annotations

import numpy as np
import pybullet as p


class SpectatorRecorder:
    def __init__(self, world, fps: float = 25.0, width: int = 400, height: int = 300,
                 target=None, distance: float = 2.6, yaw_deg: float = 45.0, pitch_deg: float = -20.0,
                 max_frames: int = 2000):
        self.world = world
        self.period = 1.0 / fps
        self.fps = fps
        self.size = (width, height)
        tgt = np.asarray(target if target is not None else (world.target_center + [0.0, 0.0, 0.0]) * 0.5, float)
        tgt[2] = max(tgt[2], 0.2)
        self.view = p.computeViewMatrixFromYawPitchRoll(tgt.tolist(), distance, yaw_deg, pitch_deg, 0, 2)
        self.proj = p.computeProjectionMatrixFOV(50.0, width / height, 0.05, 10.0)
        self.frames = []
        self.max_frames = max_frames
        self._next = None

    def _hook(self, world):
        if self._next is None:
            self._next = world.t
        if world.t + 1e-9 < self._next or len(self.frames) >= self.max_frames:
            return
        self._next += self.period
        w, h = self.size
        img = p.getCameraImage(w, h, self.view, self.proj, renderer=p.ER_TINY_RENDERER,
                               physicsClientId=world.client)
        rgb = np.reshape(np.asarray(img[2], np.uint8), (h, w, 4))[:, :, :3]
        self.frames.append(rgb.copy())

    def attach(self):
        self.world.step_hooks.append(self._hook)

    def detach(self):
        if self._hook in self.world.step_hooks:
            self.world.step_hooks.remove(self._hook)

    def save(self, path: str, every: int = 1) -> str:
        """Write the frames (GIF or MP4 by extension). Returns the path."""
        import imageio.v2 as imageio
        frames = self.frames[::every]
        if not frames:
            raise ValueError('no frames recorded')
        if path.endswith('.gif'):
            imageio.mimsave(path, frames, duration=every / self.fps, loop=0)
        else:
            imageio.mimsave(path, frames, fps=self.fps / every)
        return path

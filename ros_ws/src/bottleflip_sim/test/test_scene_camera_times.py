"""The scene-camera times of an execute request: checked, and rendered
during the execution at those times (SimServer, no ROS)."""
import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_sim.sim_server import MAX_SCENE_CAMERA_TIMES, SimServer, check_scene_camera_times, stream_periods
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_core.scenario import ARM_JOINT_NAMES


@pytest.mark.parametrize('times, text', [
    ([0.1, float('nan')], 'scene_camera_times[1]'),
    ([-0.1], 'scene_camera_times[0]: -0.1 s outside'),
    ([0.5, 0.2], 'must ascend'),
    ([5.0], 'outside [0, 4'),
    ([0.1] * (MAX_SCENE_CAMERA_TIMES + 1), f'limit {MAX_SCENE_CAMERA_TIMES}'),
])
def test_bad_times_are_refused_naming_the_field(times, text):
    with pytest.raises(ValueError, match=text.replace('[', r'\[').replace(']', r'\]')):
        check_scene_camera_times(times, 4.0)


def test_frames_are_rendered_at_the_requested_times():
    sc = load_scenario()
    got = []
    server = SimServer(sc, stream_periods(sc.sim, 0.0, 0.0, 0.0, 0.0),
                       lambda stream, world: got.append((stream, world.t)) if 'scene' in stream else None)
    try:
        q = sc.home_q
        traj = JointTrajectoryData(ARM_JOINT_NAMES, np.array([0.0, 0.5]), np.array([q, q]))
        t0 = server.t
        server.execute(traj, [], False, scene_camera_times=[0.1, 0.3])
    finally:
        server.shutdown()
    assert [s for s, _ in got] == ['scene_camera_now', 'scene_camera_now']
    dt = np.array([t for _, t in got])
    # within one 1 ms step after the requested time (the swing starts within a few steps of t0)
    assert np.all(np.abs(np.diff(dt) - 0.2) < 0.0015)
    assert 0.1 - 1e-9 <= dt[0] - t0 < 0.12

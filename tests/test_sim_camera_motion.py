"""The sim node's `camera_during_motion` parameter across a real node
process: with false (the default) the wrist camera stream pauses while a
trajectory runs (no frame stamped inside the motion) and goes on before and
after it; with true it streams throughout, at its rate of sim time."""
import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, JointState

from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_interfaces.srv import ExecuteTrajectory

MOTION_S = 2.0


@pytest.mark.parametrize('during_motion', [False, True])
def test_wrist_camera_during_a_motion(ros, during_motion):
    ros.start_node('bottleflip_sim', 'bottleflip_sim', {'rate': 1.0, 'camera_rate_hz': 10.0,
                                                        'camera_during_motion': during_motion}, name='sim')
    ros.wait_for_service('/sim/execute_trajectory', timeout=120)
    q = mc.joint_state_to_q(ros.collect(JointState, '/joint_states', 1, timeout=60)[0])
    stamps = []
    sub = ros.node.create_subscription(CameraInfo, '/camera/camera_info',
                                       lambda m: stamps.append(mc.stamp_to_sec(m.header.stamp)),
                                       qos_profile_sensor_data)
    ros.spin_for(1.5)                                   # frames before the motion
    t = np.array([0.0, MOTION_S])
    traj = JointTrajectoryData(list(ARM_JOINT_NAMES), t, np.vstack([q, q + 0.05]), np.zeros((2, 7)))
    res = ros.call(ExecuteTrajectory, '/sim/execute_trajectory',
                   ExecuteTrajectory.Request(trajectory=mc.traj_to_msg(traj)), timeout=60)
    assert res.success, res.message
    ros.spin_for(1.5)                                   # ... and after it
    ros.node.destroy_subscription(sub)
    t0, t1 = res.start_time, res.start_time + res.duration
    assert res.duration >= MOTION_S - 1e-6
    during = [s for s in stamps if t0 + 0.15 < s < t1 - 0.15]
    assert any(s < t0 for s in stamps) and any(s > t1 for s in stamps), (t0, t1, stamps)
    if during_motion:
        assert len(during) >= 10, (t0, t1, stamps)      # 10 Hz of sim time over ~1.7 s
    else:
        assert during == [], (t0, t1, during)

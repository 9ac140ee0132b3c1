"""The sim node in a randomised world (parameter randomize_world_seed): it
logs the drawn world, the same as world_randomizer draws for that seed, and
reports its joint torque sensors on /joint_states; a bad randomised-world
parameter stops it with a message naming the field. Real node processes."""
import json
import time

import numpy as np
from sensor_msgs.msg import JointState

from bottleflip_core.scenario import load_scenario
from bottleflip_sim.world_randomizer import RandomizeSpec, draw_world


def _wait_log(proc, text, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        log = proc.log(400)
        if text in log:
            return log
        if not proc.alive():
            break
        time.sleep(0.3)
    return proc.log(400)


def test_sim_node_simulates_the_drawn_world_and_reports_joint_torques(ros):
    sim = ros.start_node('bottleflip_sim', 'bottleflip_sim', {
        'randomize_world_seed': 7, 'randomize_only': 'mass,fill', 'fill_range': '[0.4, 0.6]',
        'camera_rate_hz': 0.0, 'rate': 0.0})
    log = _wait_log(sim, 'bottleflip_sim up')
    assert 'bottleflip_sim up' in log, log
    line = next(ln for ln in log.splitlines() if 'randomised world 7:' in ln)
    drawn = json.loads(line.split('randomised world 7: ', 1)[1])
    _, rec = draw_world(load_scenario(), 7, RandomizeSpec(only=('mass', 'fill'), fill_range=(0.4, 0.6)))
    assert drawn['bottle_mass_kg'] == rec['bottle_mass_kg']
    assert 0.4 <= drawn['fill_fraction'] <= 0.6 and drawn['water_model'] == 'slosh'
    assert 'world randomised 7, water slosh' in log
    msgs = ros.collect(JointState, '/joint_states', count=5, timeout=30.0)
    eff = np.array(msgs[-1].effort[:7])
    # the arm holds itself at home: the shoulder carries tens of N m (torque sensors, noise 0.1 N m)
    assert abs(eff[1]) > 10.0 and np.all(np.isfinite(eff))


def test_bad_randomised_world_parameter_names_the_field(ros):
    sim = ros.start_node('bottleflip_sim', 'bottleflip_sim', {'randomize_world_seed': 1,
                                                              'randomize_only': 'mass,colour'})
    t0 = time.monotonic()
    while sim.alive() and time.monotonic() - t0 < 60.0:
        time.sleep(0.3)
    assert sim.popen.poll() == 2, sim.log()
    assert "unknown quantity 'colour'" in sim.log()

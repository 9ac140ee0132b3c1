# The default bottleflip scenario: the world as data (DESIGN.md "Physical defaults").
# Frames: world at the robot base, z up (REP 103). SI units throughout.
# This file is the ONE place of every scenario value: bottleflip_core/scenario.py
# declares the sections' names, types and units but repeats no value. A user's
# scenario file is merged over this one, so it only needs the fields it changes;
# an unknown key or a wrong type is an error naming the field (e.g. bottle.mas_kg).
robot:
  profile: iiwa7            # iiwa7 (default, the paper's arm) | iiwa14 (see profiles below)
  base_xyz: [0.0, 0.0, 0.0]
  # Arm start configuration (rad): camera looking down over the start platform.
  home_q: [0.0, 0.35, 0.0, -1.55, 0.0, 1.24, 0.0]
  profiles:
    # PyBullet ships only the iiwa 14 R820 geometry; these are datasheet limits
    # applied to that geometry, an approximation stated as such.
    iiwa7:
      velocity_limits_deg_s: [98, 98, 100, 130, 140, 180, 180]
      torque_limits_nm: [176, 176, 110, 110, 110, 40, 40]
    iiwa14:
      velocity_limits_deg_s: [85, 85, 100, 75, 130, 135, 135]
      torque_limits_nm: [320, 320, 176, 176, 110, 40, 40]
  # Acceleration limits used by the planners (rad/s^2); not a datasheet value.
  acceleration_limits_rad_s2: [15, 15, 15, 15, 20, 20, 20]

gripper:                    # WSG 50 with rubber finger pads
  max_force_n: 80.0
  max_width_m: 0.110
  speed_m_s: 0.42           # finger opening speed (both fingers together), WSG 50 datasheet max
  grip_force_n: 80.0        # force used for a throw grasp
  pad_friction: 1.0         # rubber on plastic (dry), Coulomb coefficient
  pad_spinning_friction: 0.002
  # PyBullet friction anchors on the pads: a sticking contact holds its
  # anchor point instead of creeping under the solver's finite iterations
  # (friction stays Coulomb-limited by mu N). Without them the held cap creeps
  # in the grasp: release pitch-rate scatter 0.167 rad/s without, 0.069 with
  # (bench/results/grasp_anchor_{off,on}.json, 40 throws each).
  pad_friction_anchor: true
  # PyBullet never refreshes the normal of an anchored contact that sticks; in a
  # swing the gripper turns under it, and when the pads open, such stale points
  # hooked the cap and carried it for 70-500 ms (late separation); holds in
  # other wrist orientations (payload identification) leave the same stale
  # points, which kicked the bottle at release. true: the pads' cached contacts
  # are dropped when they start to open, and for one physics step before each
  # commanded motion of a holding gripper (sim/world.py).
  pad_contact_reset: true
  mass_kg: 1.2
  # Open command -> bottle free of the pads, measured in the simulator (bench/bench_sim.py).
  # The executive sends the release open this much before the planned release instant.
  release_latency_s: 0.005

bottle:                     # half-filled 0.5 l bottle (DESIGN.md)
  mass_kg: 0.5
  body_radius_m: 0.03
  body_length_m: 0.14       # base at z = 0 of the bottle frame
  neck_radius_m: 0.03       # sphere centred at z = 0.14
  neck_z_m: 0.14
  cap_radius_m: 0.01
  cap_length_m: 0.04        # cylinder from z = 0.15 to z = 0.19 (top)
  cap_z_m: 0.17             # cap cylinder centre
  com_z_m: 0.03             # water settled low
  inertia_com_kg_m2: [0.00105, 0.00105, 0.000225]   # Ixx, Iyy, Izz about the COM
  friction: 0.8             # plastic on the platform
  restitution: 0.0
  # Rolling friction (m, PyBullet's coefficient): the dissipation a rigid disc
  # lacks (flexing plastic, sloshing water). Without it a landed bottle wobbles on
  # its rim like Euler's disk for seconds. 0.0005 m gives 2.5 mN m of rolling
  # resistance: under 2 % of the 0.15 N m gravity torque about the rim.
  # Spinning (torsional) friction stays 0: a rim-edge contact has no torsional
  # lever, and PyBullet's spinning friction on a rocking rim contact toppled
  # bottles landing up to 8 deg inside the validated landing window
  # (33 re-spawned campaign landings: docs/ARCHITECTURE.md).
  rolling_friction_m: 0.0005
  spinning_friction_m: 0.0
  # Default placement on the start platform (bottle frame, world) and the
  # randomisation bounds used by scene resets with randomize_bottle.
  default_xy_offset_m: [0.0, 0.0]
  random_xy_offset_m: 0.05  # uniform in [-a, a] around the platform centre
  random_yaw_rad: 3.14159
  # The water, in the simulator only (planner and perception always use the
  # rigid totals above). rigid: part of the one rigid body. slosh: the part of
  # the water column above the bottle's COM (spin pushes it away from the COM)
  # is a separate point mass on a damped prismatic joint along the bottle
  # axis, free between settled low and pressed against the shoulder; water
  # mass = density x body-cylinder volume x fill. The totals above stay the
  # whole bottle's with the water settled: the shell gets the rest
  # (bottleflip_sim/slosh.py; docs/ARCHITECTURE.md "Water that moves").
  water:
    model: rigid            # rigid | slosh
    fill_fraction: 0.5      # of the body cylinder's volume (0.5: 0.198 kg of water, 0.113 kg of it sliding)
    density_kg_m3: 1000.0
    # water mass / viscous coefficient: a column 7 cm short of the top falls
    # through it in ~0.15 s, like water running down a flipped bottle.
    damping_time_s: 0.05

start_platform:
  center_xyz: [0.55, 0.0, 0.0]   # top centre
  size_xyz: [0.20, 0.20, 0.75]   # the column reaches the floor
  friction: 0.8

target_platform:
  center_xyz: [2.10, 0.30, 0.0]  # top centre; one flip is feasible for the iiwa7 from ~2.0 m (bench/results/frontier.json)
  size_xyz: [0.20, 0.20, 0.75]
  friction: 0.8

floor:
  z_m: -0.75
  friction: 0.8

camera:                     # wrist RGB-D camera, fixed to the gripper body
  parent: gripper_body
  # Pose of the camera optical frame C (z forward, x right, y down) in the
  # gripper body frame; see robot_model.py for the frames.
  # Mounted beside the gripper body 60 mm out from the flange and tilted 0.2 rad
  # (roll) towards the fingers' centre line: from home_q the whole bottle is in
  # view for every placement within +-5 cm of the start platform centre, and the
  # finger tips no longer hide it (perception helper, bench_perception.py).
  xyz: [0.0, -0.065, 0.06]
  rpy: [-0.2, 0.0, 0.0]
  width: 320
  height: 240
  fx: 277.0
  fy: 277.0
  cx: 159.5
  cy: 119.5
  near_m: 0.05
  far_m: 3.0
  depth_noise:
    enabled: true
    sigma_base_m: 0.0005     # sigma(z) = base + quad * z^2 (structured-light style)
    sigma_quad_per_m: 0.0015
    dropout_fraction: 0.01   # pixels set to NaN (invalid) at random

scene_camera:               # fixed RGB-D camera over the target area (issue 14: learning from misses)
  # Mounted on a stand over the target platform: `parent` target_platform means
  # xyz / look_at_xyz are in a world-aligned frame at the target platform's top
  # centre (the camera moves with the target, as if the stand were carried along);
  # `world` means world coordinates. The optical frame looks from xyz at
  # look_at_xyz with its image rows along world -z (no roll). From 0.55 m
  # beside and 0.95 m above the platform it sees the bottle's top and one side
  # (so its tilt is observable) and the floor out to ~0.5 m around the platform.
  parent: target_platform   # target_platform | world
  xyz: [0.0, -0.55, 0.95]
  look_at_xyz: [0.0, 0.0, 0.0]
  width: 480
  height: 360
  fx: 400.0
  fy: 400.0
  cx: 239.5
  cy: 179.5
  near_m: 0.1
  far_m: 4.0
  depth_noise:
    enabled: true
    sigma_base_m: 0.0005
    sigma_quad_per_m: 0.0015
    dropout_fraction: 0.01
  # Rendering (TinyRenderer, CPU) costs ~50 ms a frame: the sim node streams it at
  # this rate only while no trajectory runs (0: off), renders once after each
  # throw has settled, and on request (scene_camera/render).
  rate_hz: 0.5

sim:
  # Physics at 2 kHz, the arm controller at the KUKA's 1 kHz (torque held over two
  # physics steps). At 1 kHz the held cap slipped in the pads in the last 50 ms of a
  # fast swing, and how much was numerically chaotic (pad friction 1.0 vs 0.999:
  # up to 0.5 rad/s of pitch rate at the release); at 2 kHz the release pitch-rate
  # sd over 40 throws is 0.028 rad/s against 0.077 (docs/ARCHITECTURE.md).
  physics_rate_hz: 2000
  control_rate_hz: 1000
  joint_state_rate_hz: 100
  camera_rate_hz: 5
  bottle_pose_rate_hz: 50
  # Real-time factor: 1.0 = real time, k = k times real time, 0 = as fast as possible.
  rate: 0.0
  gravity_m_s2: 9.81
  # PyBullet's constraint-solver iterations per physics step (its default is 50).
  solver_iterations: 50
  settle_speed_m_s: 0.01     # bottle at rest below this speed ...
  settle_omega_rad_s: 0.1    # ... and this angular speed
  max_flight_time_s: 3.0
  # How long after the first impact the bottle may take to come to rest (s). In PyBullet the
  # bottle's cylinder rocks on its base rim for seconds (tilt swinging to ~30 deg, low-COM
  # bottles on low-friction platforms): over 2235 settled randomised throws the settle time
  # was median 1.15 s, p99 3.96 s, and its tail halved every ~0.5 s up to the old 5 s window,
  # beyond which 24 throws were cut off as not_settled, most at rest tilts under 5 deg
  # (docs/ARCHITECTURE.md, "Physics facts"). 10 s waits out that tail.
  max_settle_time_s: 10.0
  # The simulated world's own imperfections, unknown to planner and perception
  # (all zero here: the ideal arm; bottleflip_sim/world_randomizer.py draws them).
  joint_friction_nm: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # Coulomb friction per arm joint
  actuation_delay_s: 0.0     # arm torque applied this long after it is computed (whole physics steps)
  gripper_open_delay_s: 0.0  # open command -> fingers start moving
  # The arm's joint torque sensors (the iiwa has one in every joint): the
  # torque each joint applies, plus Gaussian noise of this sigma per sample
  # (/joint_states effort; payload identification).
  torque_sensor_noise_nm: 0.1

success:
  upright_tolerance_deg: 10.0
  flip_tolerance_deg: 60.0

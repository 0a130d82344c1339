# MuJoCo UR10 sim bridge node (hqp_dmp_ros/sim_bridge_node.py).
sim_bridge:
  ros__parameters:
    mode: servo                 # servo (dynamics) | kinematic (exact integration)
    lockstep: false             # true: sim time advances control_period per command
    control_period: 0.01        # s, = 1 / controller rate
    publish_rate: 125.0         # Hz, free-running /joint_states rate (a CB3's)
    real_time_factor: 1.0
    robot: ur10                 # the controller's robot
    # initial_q (rad) defaults to the robot description's start posture, for the URs
    # [0, -pi/2, pi/2, -pi/2, -pi/2, 0]; timeout_deceleration to its acceleration limit.
    command_timeout: 0.0        # s; 0 = hold the last command forever, like the real driver
    publish_clock: true
    frame_id: base_link
    lockstep_kick: 0.5          # wall s
    description_uris: package   # package:// | file:// mesh URIs in /robot_description
    viewer: false               # MuJoCo viewer, only if a display is present

# HQP controller node (hqp_dmp_ros/controller_node.py). `ros2 param describe` gives each parameter's
# meaning and range; values here are the defaults a UR10 run uses.
controller:
  ros__parameters:
    rate: 100.0                 # Hz, steady clock (sim time with use_sim_time)
    max_catch_up: 5             # wall time: missed cycles run at once after a stall (0: drop)
    mode: tracking              # tracking (/dmp/target) | attractor (/goal)
    stack: table_4_4_smooth     # config/stacks/<preset>.yaml: the default, tool0 + links + posture
    safe_exit: predict          # zero | predict | hold (Alg. 3)
    max_iterations: 100         # active-search cap
    kappa: 0.2                  # inequality task gain (Eqs. 3.5, 3.9, 3.11)
    robot: ur10                 # ur10 | ur5 | ur3 | panda | a URDF path (with tool_frame)
    # acceleration_limits (rad/s^2 per joint, Eq. 3.7; each capped at acceleration_limit) and
    # velocity_limits (rad/s) default to the robot description's: 5 rad/s^2 at every joint
    # (MoveIt's UR value; Franka's published limits on the Panda) and, for the UR10, the CB3's
    # [2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416].
    velocity_scale: 1.0         # fraction of velocity_limits used as bounds (Eq. 3.6)
    state_timeout: 0.05         # s: older joint states stop the arm (CB3 publishes at 125 Hz)
    target_timeout: 0.1         # s: older /dmp/target -> hold position
    max_obstacle_speed: 1.0     # m/s: faster /obstacles estimates are untrusted (held + margin)
    frame_id: base_link
    joint_prefix: ''
    status_rate: 10.0           # Hz of /hqp/status (p50/p99 of the ticks in between); 0: every tick
    twist_timeout: 0.1          # s by stamp: an older /hqp/twist_cmd is stale and ramps to zero
    twist_ramp: 0.2             # s over which a stale twist ramps to zero

# DMP trajectory generator node (hqp_dmp_ros/dmp_node.py); `ros2 param describe` explains each.
dmp_generator:
  ros__parameters:
    rate: 100.0                 # Hz, the controller rate
    demo: ellipsoid_arc         # ellipsoid_arc (5.17) | minimum_jerk (5.16) | csv | mcap
    arc_table: '6.1'            # the UR10 arc of Table 6.1 (or '5.2')
    demo_path: ''
    demo_topic: /hqp/end_effector
    demo_start: [0.0, 0.0, 0.0]
    demo_goal: [0.3, 0.3, 0.3]
    demo_duration: 10.0         # s
    fit: trajectory
    formulation: modified       # schaal (5.1) | goal_separated (5.5) | modified (5.7) | prada (5.9)
    tau: 10.0                   # s; Table 6.1: t_f = tau
    n_basis: 100
    alpha_c: 0.0                # Eq. 5.8 phase stopping; 0 = off
    coupling: none              # none | steering (5.19) | dynamic_potential (4.14)
    closed_loop: true           # restart from the measured end-effector (6.3.3)
    goal_velocity_limit: 0.25   # m/s, goal travel when re-targeted mid-motion
    goal_tolerance: 0.005       # m
    substeps: 1
    robot: ur10                 # the controller's robot, for its reach
    reach_clip: true            # clip targets to the robot's reach sphere (WARN in /dmp/status)
    reach_margin: 0.05          # m inside the farthest reachable point
    feedback_timeout: 0.2       # s
    frame_id: base_link
    orientation: false          # also plan the tool orientation (quaternion DMP, /goal_pose)
    demo_start_orientation: [0.0, 0.0, 0.0, 1.0]   # synthetic demos: quaternion x, y, z, w
    demo_goal_orientation: [0.0, 0.0, 0.0, 1.0]
    goal_angular_velocity_limit: 1.0   # rad/s, goal orientation travel when re-targeted
    goal_orientation_tolerance: 0.005  # rad

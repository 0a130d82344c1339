# DMP trajectory generator node (dmp_generator/node.py).
dmp_generator:
  ros__parameters:
    rate: 100.0                 # Hz, the controller rate
    demo: ellipsoid_arc         # ellipsoid_arc (5.17) | minimum_jerk (5.16) | csv | mcap
    arc_table: table_6_1        # the UR10 arc of Table 6.1 (or table_5_2)
    demo_file: ''
    demo_topic: /hqp/end_effector
    demo_start: [0.0, 0.0, 0.0]
    demo_goal: [0.3, 0.3, 0.3]
    formulation: modified       # schaal (5.1) | goal_separated (5.5) | modified (5.7) | prada (5.9)
    tau: 10.0                   # s, Table 6.1: t_f = tau
    n_basis: 50
    alpha_phase_stop: 0.0       # Eq. 5.8; 0 = off
    coupling: none              # none | steering (5.19) | potential (4.14)
    closed_loop: true           # feed the measured end-effector back (6.3.3)
    feedback_timeout: 0.2       # s
    frame_id: base_link

# hqp-dmp sweep: worst scene 2 (sweep_29_0556, unavoidable, goal free): min clearance -32.5 cm, goal error 15.4 cm, 345 contact steps.
# Rerun: hqp-dmp run /tmp/campaign640/worst_2.yaml
name: sweep_29_0556
description: 'hqp-dmp sweep scene 556 of seed 29: tracking, 2 obstacle(s), 1 moving'
duration: 12.0
initial_q: [0.199075, -3.035963, 2.345919, -1.890392, -0.005677, 0.474303]
mode: tracking
dmp: {demo: ellipsoid_arc, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [0.24761, -0.38834, -0.56052]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [-0.4268, -0.5893, 0.2182]
  radius: 0.2935
  velocity: [0.1284, 0.1742, -0.0463]
- name: obstacle_1
  appear: 0.0
  center: [0.0578, -0.3039, -0.1928]
  semi_axes: [0.1098, 0.2439, 0.065]
  orientation: [0.514179, 0.69057, -0.462288, 0.212185]
expect:
  sweep:
    seed: 29
    index: 556
    goal_q: [2.662213, 2.949885, -1.50139, -2.490315, 0.76639, -1.848513]
    goal_inside: false

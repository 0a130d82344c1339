# hqp-dmp sweep: worst scene 1 (sweep_47_0083, unavoidable, goal free): min clearance -38.4 cm, goal error 0.0 cm, 193 contact steps.
# Rerun: hqp-dmp run /tmp/campaign47/worst_1.yaml
name: sweep_47_0083
description: 'hqp-dmp sweep scene 83 of seed 47: tracking, 1 obstacle(s), 1 moving'
duration: 18.0
initial_q: [-2.805264, -0.390662, 2.069114, 0.028685, 2.529808, 0.26884]
mode: tracking
dmp: {demo: minimum_jerk, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [0.35884, 0.26411, 0.44175]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [1.3384, -0.2525, -1.029]
  radius: 0.3402
  velocity: [-0.3578, 0.063, 0.3162]
expect:
  sweep:
    seed: 47
    index: 83
    goal_q: [0.446831, -1.777662, 2.063603, -0.036002, 2.639549, -2.106647]
    goal_inside: false

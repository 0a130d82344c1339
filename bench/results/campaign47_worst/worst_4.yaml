# hqp-dmp sweep: worst scene 4 (sweep_47_0015, unavoidable, goal free): min clearance -27.9 cm, goal error 0.0 cm, 290 contact steps.
# Rerun: hqp-dmp run /tmp/campaign47/worst_4.yaml
name: sweep_47_0015
description: 'hqp-dmp sweep scene 15 of seed 47: attractor, 2 obstacle(s), 2 moving'
duration: 18.0
initial_q: [1.194304, 2.96041, -1.378649, -2.740493, 2.419852, 2.243754]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [0.10392, 0.27129, 0.51918]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.9326, -0.3716, -0.0421]
  radius: 0.2636
  velocity: [-0.2625, 0.087, 0.035]
- name: obstacle_1
  appear: 0.0
  center: [0.0556, 0.3441, -0.4313]
  semi_axes: [0.169, 0.1222, 0.3132]
  orientation: [-0.601757, -0.359827, 0.382887, 0.601507]
  velocity: [-0.0844, -0.2052, 0.1603]
expect:
  sweep:
    seed: 47
    index: 15
    goal_q: [-0.944389, -0.657029, -2.287413, -2.233823, 0.535501, 1.585798]
    goal_inside: false

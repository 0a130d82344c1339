# hqp-dmp sweep: worst scene 1 (sweep_29_0191, unavoidable, goal free): min clearance -40.5 cm, goal error 8.1 cm, 235 contact steps.
# Rerun: hqp-dmp run /tmp/campaign640/worst_1.yaml
name: sweep_29_0191
description: 'hqp-dmp sweep scene 191 of seed 29: attractor, 6 obstacle(s), 3 moving'
duration: 12.0
initial_q: [-0.932685, -0.187388, -2.270272, 2.790264, 0.395056, 0.075585]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.12333, 0.21632, -0.24956]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [-0.0433, 0.1858, -0.0715]
  radius: 0.0914
- name: obstacle_1
  appear: 0.0
  center: [0.5641, -0.2104, -0.6238]
  radius: 0.2765
  velocity: [-0.1814, 0.176, 0.1489]
- name: obstacle_2
  appear: 0.0
  center: [0.1147, -0.3017, 0.1517]
  radius: 0.1357
  velocity: [0.0744, 0.278, 0.0305]
- name: obstacle_3
  appear: 0.0
  center: [-0.1558, 0.3024, -0.0727]
  semi_axes: [0.0595, 0.0537, 0.2996]
  orientation: [-0.478717, 0.269881, 0.126393, -0.825844]
- name: obstacle_4
  appear: 0.0
  center: [0.2085, -0.0189, 0.3552]
  radius: 0.0522
- name: obstacle_5
  appear: 0.0
  center: [0.3058, 0.9409, 0.2223]
  radius: 0.3357
  velocity: [-0.1098, -0.4677, -0.06]
expect:
  sweep:
    seed: 29
    index: 191
    goal_q: [-0.362572, -2.944279, -2.241234, -2.08182, 1.629711, 2.765989]
    goal_inside: false

# hqp-dmp sweep: worst scene 2 (sweep_47_0554, unavoidable, goal free): min clearance -32.9 cm, goal error 0.0 cm, 191 contact steps.
# Rerun: hqp-dmp run /tmp/campaign47/worst_2.yaml
name: sweep_47_0554
description: 'hqp-dmp sweep scene 554 of seed 47: tracking, 4 obstacle(s), 4 moving'
duration: 18.0
initial_q: [2.627906, -2.253302, -2.329976, -2.053695, -0.465257, 0.42536]
mode: tracking
dmp: {demo: ellipsoid_arc, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.35533, -0.11555, 0.50417]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.1957, -1.1677, 0.753]
  radius: 0.3412
  velocity: [-0.0518, 0.3683, -0.257]
- name: obstacle_1
  appear: 0.0
  center: [0.3558, 0.0496, 0.358]
  radius: 0.065
  velocity: [-0.1316, -0.1166, -0.077]
- name: obstacle_2
  appear: 0.0
  center: [-1.2573, -1.188, -0.1054]
  semi_axes: [0.1675, 0.3482, 0.176]
  orientation: [0.599352, 0.037773, 0.798331, -0.044918]
  velocity: [0.1929, 0.1912, 0.1017]
- name: obstacle_3
  appear: 0.0
  center: [0.44, -0.6972, 0.7679]
  radius: 0.058
  velocity: [-0.1438, 0.1519, -0.237]
expect:
  sweep:
    seed: 47
    index: 554
    goal_q: [0.551218, 2.725432, 2.134112, -1.044661, -2.545169, -2.965611]
    goal_inside: false

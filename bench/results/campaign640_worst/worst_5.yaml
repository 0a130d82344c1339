# hqp-dmp sweep: worst scene 5 (sweep_29_0347, unavoidable, goal free): min clearance -27.6 cm, goal error 0.0 cm, 190 contact steps.
# Rerun: hqp-dmp run /tmp/campaign640/worst_5.yaml
name: sweep_29_0347
description: 'hqp-dmp sweep scene 347 of seed 29: tracking, 2 obstacle(s), 2 moving'
duration: 12.0
initial_q: [0.83246, 0.364274, -2.067561, -2.448749, 1.212737, 1.020846]
mode: tracking
dmp: {demo: ellipsoid_arc, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.54485, -0.54791, 0.77892]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.1995, 0.2161, 1.1973]
  semi_axes: [0.3434, 0.189, 0.2681]
  orientation: [-0.646311, 0.118097, 0.204181, -0.725704]
  velocity: [-0.1036, -0.0888, -0.4759]
- name: obstacle_1
  appear: 0.0
  center: [-0.4596, 0.181, 0.0216]
  semi_axes: [0.1504, 0.1677, 0.1526]
  orientation: [-0.108079, 0.728364, 0.487862, 0.468824]
  velocity: [0.1359, -0.0147, 0.2318]
expect:
  sweep:
    seed: 29
    index: 347
    goal_q: [-2.501974, -1.412675, 1.180423, -0.095868, 2.138241, 0.381163]
    goal_inside: false

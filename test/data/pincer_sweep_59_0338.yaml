# Three moving ellipsoids converging on the upper arm (bench/results/pincer_s7.md).
# Frozen from hqp-dmp sweep --seed 59, scene 338.
name: sweep_59_0338
description: 'hqp-dmp sweep scene 338 of seed 59 (frozen for test/test_pinch_escape_verified.py):
  attractor, 4 obstacles, 3 moving'
duration: 18.0
initial_q:
- 0.238081
- -1.18391
- -0.463331
- 2.922066
- 2.019895
- 1.597261
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.01938
  - 0.81212
  - -0.11122
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - 1.0219
  - 0.0923
  - 0.2374
  semi_axes:
  - 0.3423
  - 0.1167
  - 0.1654
  orientation:
  - -0.497465
  - -0.283768
  - -0.017489
  - -0.819572
  velocity:
  - -0.3516
  - 0.1306
  - 0.0936
- name: obstacle_1
  appear: 0.0
  center:
  - -1.0428
  - -0.6081
  - -0.4049
  semi_axes:
  - 0.2241
  - 0.1148
  - 0.2044
  orientation:
  - -0.379071
  - -0.583201
  - 0.717376
  - -0.039405
  velocity:
  - 0.2641
  - 0.2904
  - 0.1352
- name: obstacle_2
  appear: 0.0
  center:
  - 1.1567
  - 0.7112
  - 0.5371
  semi_axes:
  - 0.3025
  - 0.1001
  - 0.1972
  orientation:
  - -0.368202
  - 0.526647
  - 0.71717
  - 0.269701
  velocity:
  - -0.3624
  - -0.0543
  - -0.0035
- name: obstacle_3
  appear: 0.0
  center:
  - 0.114
  - 0.3481
  - 0.8605
  radius: 0.0823

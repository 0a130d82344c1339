# Two moving spheres and a static one holding the upper arm and the forearm; the hard
# level infeasible from 1.9 s, no pinch (bench/results/infeasible_s9.md).
# Frozen from hqp-dmp sweep --seed 61, scene 86.
name: sweep_61_0086
description: 'hqp-dmp sweep scene 86 of seed 61 (frozen for test/test_pinch_escape.py):
  attractor, 3 obstacles, 2 moving'
duration: 18.0
initial_q:
- 1.580497
- -1.486276
- 1.211711
- 2.822844
- -2.043111
- -1.179696
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.46293
  - -0.17551
  - -0.16533
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - -0.4537
  - 1.1652
  - -0.4251
  radius: 0.1636
  velocity:
  - 0.0324
  - -0.2819
  - 0.1743
- name: obstacle_1
  appear: 0.0
  center:
  - -1.4088
  - -0.3123
  - 0.946
  radius: 0.0808
  velocity:
  - 0.2906
  - 0.1338
  - -0.1682
- name: obstacle_2
  appear: 0.0
  center:
  - -0.504
  - 0.2631
  - 0.7496
  radius: 0.245

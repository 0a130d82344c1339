# sweep_11_0536 (avoidable, goal free, tracking, 3 obstacles, 2 moving): clearance -21.3 cm in hqp-dmp sweep --scenes 650 --seed 11
name: sweep_11_0536
description: 'hqp-dmp sweep scene 536 of seed 11: tracking, 3 obstacle(s), 2 moving'
duration: 12.0
initial_q:
- 2.838552
- -1.682562
- -1.887685
- -2.424451
- 1.922992
- -0.539829
mode: tracking
dmp:
  demo: minimum_jerk
  tau: 6.0
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.07365
  - 0.38419
  - 0.80117
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - -1.6364
  - -0.6377
  - -0.0361
  radius: 0.2209
  velocity:
  - 0.3477
  - 0.193
  - 0.1393
- name: obstacle_1
  appear: 0.0
  center:
  - 0.5945
  - 0.0741
  - 0.574
  radius: 0.0993
  velocity:
  - -0.1925
  - -0.1271
  - -0.0461
- name: obstacle_2
  appear: 0.0
  center:
  - 0.0718
  - 0.2041
  - 0.5191
  radius: 0.1593
expect:
  sweep:
    seed: 11
    index: 536
    goal_q:
    - 1.127728
    - -0.435801
    - -1.478717
    - 2.773319
    - 0.752495
    - -0.270138
    goal_inside: false

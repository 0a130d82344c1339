# sweep_11_0564 (avoidable, goal free, tracking, 5 obstacles, 5 moving): clearance -13.4 cm in hqp-dmp sweep --scenes 650 --seed 11
name: sweep_11_0564
description: 'hqp-dmp sweep scene 564 of seed 11: tracking, 5 obstacle(s), 5 moving'
duration: 12.0
initial_q:
- -0.075695
- -1.062583
- -2.124183
- -2.476158
- -2.696914
- 0.1064
mode: tracking
dmp:
  demo: minimum_jerk
  tau: 6.0
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - 0.19254
  - -0.26416
  - 0.7588
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - -0.1952
  - -0.7773
  - -0.2255
  radius: 0.2393
  velocity:
  - 0.0336
  - 0.1922
  - 0.2728
- name: obstacle_1
  appear: 0.0
  center:
  - -0.2267
  - -1.4397
  - -0.6578
  radius: 0.1454
  velocity:
  - 0.0593
  - 0.2253
  - 0.2625
- name: obstacle_2
  appear: 0.0
  center:
  - -0.8309
  - -1.3893
  - 0.9389
  semi_axes:
  - 0.2942
  - 0.2252
  - 0.2478
  orientation:
  - 0.504311
  - 0.313355
  - -0.275736
  - -0.755943
  velocity:
  - 0.2206
  - 0.3104
  - -0.0389
- name: obstacle_3
  appear: 0.0
  center:
  - 0.5654
  - 0.5598
  - 0.8852
  semi_axes:
  - 0.2158
  - 0.1684
  - 0.2706
  orientation:
  - 0.642509
  - 0.240039
  - 0.06887
  - -0.724445
  velocity:
  - -0.0835
  - -0.145
  - -0.0384
- name: obstacle_4
  appear: 0.0
  center:
  - -0.6362
  - -0.997
  - 0.9086
  radius: 0.2904
  velocity:
  - 0.1395
  - 0.1795
  - -0.0569
expect:
  sweep:
    seed: 11
    index: 564
    goal_q:
    - 2.981552
    - -0.963237
    - -2.183555
    - -0.571461
    - -0.77047
    - -1.787576
    goal_inside: false

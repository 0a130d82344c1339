# sweep_11_0402 (avoidable, goal free, tracking, 6 obstacles, 6 moving): clearance -27.4 cm in hqp-dmp sweep --scenes 650 --seed 11
name: sweep_11_0402
description: 'hqp-dmp sweep scene 402 of seed 11: tracking, 6 obstacle(s), 6 moving'
duration: 12.0
initial_q:
- 2.183134
- -1.590826
- -0.63471
- 3.002766
- -1.936957
- -2.669835
mode: tracking
dmp:
  demo: ellipsoid_arc
  tau: 6.0
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.12002
  - 0.06128
  - 0.83392
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - 1.3423
  - 0.0958
  - 0.2785
  semi_axes:
  - 0.1258
  - 0.139
  - 0.2105
  orientation:
  - 0.260634
  - 0.381889
  - 0.834694
  - -0.299194
  velocity:
  - -0.3872
  - -0.0736
  - 0.2272
- name: obstacle_1
  appear: 0.0
  center:
  - 0.0702
  - -0.12
  - 1.6428
  radius: 0.1335
  velocity:
  - 0.0695
  - -0.2113
  - -0.406
- name: obstacle_2
  appear: 0.0
  center:
  - 0.6226
  - -0.1819
  - 0.4266
  radius: 0.1038
  velocity:
  - -0.1602
  - 0.0076
  - 0.156
- name: obstacle_3
  appear: 0.0
  center:
  - -0.4192
  - -0.1879
  - 1.3961
  semi_axes:
  - 0.2545
  - 0.0687
  - 0.11
  orientation:
  - 0.222932
  - 0.504131
  - -0.077566
  - -0.830745
  velocity:
  - 0.1081
  - -0.0041
  - -0.1035
- name: obstacle_4
  appear: 0.0
  center:
  - -0.4265
  - -0.4714
  - 0.8583
  semi_axes:
  - 0.2713
  - 0.1797
  - 0.0983
  orientation:
  - -0.222896
  - -0.129213
  - -0.095892
  - -0.961471
  velocity:
  - 0.1082
  - 0.0792
  - 0.0318
- name: obstacle_5
  appear: 0.0
  center:
  - 1.6325
  - 0.067
  - -0.4068
  radius: 0.2572
  velocity:
  - -0.3613
  - -0.027
  - 0.2798
expect:
  sweep:
    seed: 11
    index: 402
    goal_q:
    - 0.090042
    - -2.567871
    - 1.612988
    - 0.346581
    - 3.098654
    - 2.95584
    goal_inside: false

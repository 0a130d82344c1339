# sweep_11_0083 (avoidable, goal free, attractor, 6 obstacles, 5 moving): clearance -15.8 cm in hqp-dmp sweep --scenes 650 --seed 11
name: sweep_11_0083
description: 'hqp-dmp sweep scene 83 of seed 11: attractor, 6 obstacle(s), 5 moving'
duration: 12.0
initial_q:
- -1.540995
- -1.995871
- -0.894822
- -2.807175
- 2.836515
- 0.442567
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.0559
  - 0.20064
  - 0.50956
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - 0.2748
  - 0.1539
  - 1.0358
  radius: 0.2124
  velocity:
  - -0.1181
  - 0.0804
  - -0.1925
- name: obstacle_1
  appear: 0.0
  center:
  - -0.6037
  - 0.2419
  - 1.1075
  semi_axes:
  - 0.3008
  - 0.1001
  - 0.1612
  orientation:
  - 0.300901
  - -0.286293
  - 0.891347
  - -0.181647
  velocity:
  - 0.2327
  - 0.0246
  - -0.1981
- name: obstacle_2
  appear: 0.0
  center:
  - 0.4682
  - 0.6922
  - -0.1614
  radius: 0.0964
  velocity:
  - -0.2282
  - -0.0896
  - 0.4009
- name: obstacle_3
  appear: 0.0
  center:
  - -0.0164
  - 0.8442
  - 0.2623
  semi_axes:
  - 0.2026
  - 0.2577
  - 0.2639
  orientation:
  - -0.959351
  - -0.104218
  - -0.240998
  - -0.103465
  velocity:
  - 0.0103
  - -0.1413
  - 0.4406
- name: obstacle_4
  appear: 0.0
  center:
  - -0.5287
  - 0.6813
  - 0.1747
  semi_axes:
  - 0.1617
  - 0.0522
  - 0.1674
  orientation:
  - -0.27629
  - -0.347107
  - 0.099351
  - -0.890679
  velocity:
  - 0.2866
  - -0.1217
  - 0.2355
- name: obstacle_5
  appear: 0.0
  center:
  - -0.2667
  - 0.5619
  - 0.4804
  semi_axes:
  - 0.274
  - 0.0514
  - 0.3262
  orientation:
  - -0.048487
  - -0.170757
  - -0.88447
  - 0.431513
expect:
  sweep:
    seed: 11
    index: 83
    goal_q:
    - 0.361007
    - -0.058074
    - -2.687303
    - -0.256895
    - 1.079369
    - -1.180922
    goal_inside: false

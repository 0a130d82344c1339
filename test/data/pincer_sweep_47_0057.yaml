# A pincer: obstacles closing on the upper arm and forearm from opposite sides (bench/results/
# sweep_contacts.md). Frozen from hqp-dmp sweep --seed 47, scene 57.
name: sweep_47_0057
description: 'hqp-dmp sweep scene 57 of seed 47 (frozen for test/test_pinch_escape.py):
  tracking, 6 moving obstacles closing on the arm'
duration: 12.0
initial_q:
- -0.188981
- -0.589367
- -2.495871
- -0.227195
- -0.663273
- -2.596398
mode: tracking
dmp:
  demo: minimum_jerk
  tau: 6.0
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - 0.1209
  - -0.09692
  - 0.59059
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - -0.7071
  - -0.2402
  - 0.3623
  semi_axes:
  - 0.3327
  - 0.245
  - 0.1155
  orientation:
  - 0.400374
  - 0.797394
  - 0.368467
  - 0.260952
  velocity:
  - 0.1944
  - 0.0532
  - 0.0642
- name: obstacle_1
  appear: 0.0
  center:
  - 0.9512
  - 0.4138
  - -1.191
  semi_axes:
  - 0.126
  - 0.3312
  - 0.145
  orientation:
  - -0.088604
  - 0.988921
  - 0.028063
  - -0.115747
  velocity:
  - -0.1955
  - -0.1004
  - 0.413
- name: obstacle_2
  appear: 0.0
  center:
  - 0.9312
  - 0.2806
  - 1.516
  radius: 0.118
  velocity:
  - -0.2873
  - -0.0586
  - -0.2995
- name: obstacle_3
  appear: 0.0
  center:
  - -1.2155
  - -0.3578
  - 0.4914
  radius: 0.1667
  velocity:
  - 0.3204
  - 0.0967
  - 0.0141
- name: obstacle_4
  appear: 0.0
  center:
  - -0.736
  - -0.0354
  - 0.2487
  radius: 0.1851
  velocity:
  - 0.3439
  - 0.0876
  - 0.1806
- name: obstacle_5
  appear: 0.0
  center:
  - -0.5081
  - -0.1058
  - 0.3203
  semi_axes:
  - 0.1257
  - 0.2353
  - 0.2168
  orientation:
  - -0.329405
  - 0.78763
  - -0.274855
  - 0.442252
  velocity:
  - 0.2318
  - 0.0593
  - 0.1196

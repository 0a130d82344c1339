# A pincer: obstacles closing on the arm from opposite sides (bench/results/sweep_contacts.md).
# Frozen from hqp-dmp sweep --seed 47, scene 91.
name: sweep_47_0091
description: 'hqp-dmp sweep scene 91 of seed 47 (frozen for test/test_pinch_escape.py):
  attractor, 5 obstacles'
duration: 12.0
initial_q:
- -1.736791
- -1.113363
- 1.653637
- -1.990135
- 1.035418
- 3.006046
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.02824
  - 0.44426
  - 0.75127
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - 0.2859
  - 0.0769
  - 1.2249
  semi_axes:
  - 0.2387
  - 0.1222
  - 0.2042
  orientation:
  - -0.430781
  - 0.137103
  - -0.327879
  - 0.829533
  velocity:
  - -0.0881
  - 0.0207
  - -0.1178
- name: obstacle_1
  appear: 0.0
  center:
  - -0.152
  - -0.3953
  - 1.0193
  semi_axes:
  - 0.1673
  - 0.0598
  - 0.0649
  orientation:
  - 0.047565
  - 0.070828
  - 0.522467
  - 0.84838
  velocity:
  - 0.0536
  - 0.0442
  - -0.1805
- name: obstacle_2
  appear: 0.0
  center:
  - 0.223
  - -0.5691
  - 0.8328
  radius: 0.1083
  velocity:
  - -0.1184
  - 0.0315
  - -0.1749
- name: obstacle_3
  appear: 0.0
  center:
  - 0.3394
  - -0.4001
  - 0.3245
  semi_axes:
  - 0.3066
  - 0.0656
  - 0.2521
  orientation:
  - -0.049745
  - -0.551934
  - -0.345896
  - -0.757133
- name: obstacle_4
  appear: 0.0
  center:
  - 0.1352
  - 0.0589
  - 0.6988
  semi_axes:
  - 0.0623
  - 0.0636
  - 0.2445
  orientation:
  - -0.22514
  - 0.268003
  - 0.333448
  - -0.875385

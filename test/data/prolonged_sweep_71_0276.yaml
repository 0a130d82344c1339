# Six moving obstacles; the arm at rest where a certified escape of the 0.6 s hold ended
# (2.49 s into seed 71's scene 276 in the sweep, ROS, the tracker), obstacles moved there;
# every candidate of the hold family touches (bench/results/c276_s10.md).
# Frozen from hqp-dmp sweep --seed 71, scene 276 (campaign71/rows_db8aa5c.jsonl).
name: sweep_71_0276
description: 'hqp-dmp sweep scene 276 of seed 71 at 2.49 s of its sweep run (frozen
  for test/test_pinch_escape.py): attractor, 6 obstacles, 6 moving'
duration: 18.0
initial_q:
- -0.095462
- -3.791542
- 1.416066
- -0.757179
- 2.71256
- -1.48
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.4081
  - 0.11036
  - -0.51816
obstacles:
- name: obstacle_0
  appear: 0.0
  semi_axes:
  - 0.1104
  - 0.1294
  - 0.2689
  orientation:
  - 0.649325
  - -0.672908
  - -0.146914
  - -0.322473
  center:
  - -0.3729
  - 0.1592
  - 0.9943
  velocity:
  - -0.3565
  - 0.167
  - 0.0791
- name: obstacle_1
  appear: 0.0
  radius: 0.1074
  center:
  - -0.475
  - -0.0279
  - 0.9316
  velocity:
  - -0.4574
  - -0.1582
  - 0.1001
- name: obstacle_2
  appear: 0.0
  radius: 0.1707
  center:
  - -0.4747
  - 1.1197
  - -0.0985
  velocity:
  - 0.0456
  - -0.3105
  - -0.0112
- name: obstacle_3
  appear: 0.0
  semi_axes:
  - 0.15
  - 0.1184
  - 0.3297
  orientation:
  - -0.378449
  - 0.084111
  - -0.906054
  - -0.169608
  center:
  - -0.3731
  - 0.2152
  - 0.8756
  velocity:
  - -0.2383
  - 0.1509
  - 0.053
- name: obstacle_4
  appear: 0.0
  semi_axes:
  - 0.2372
  - 0.1751
  - 0.333
  orientation:
  - 0.071028
  - -0.888352
  - -0.417752
  - 0.176831
  center:
  - 0.0012
  - 0.0538
  - 0.7491
  velocity:
  - 0.3464
  - -0.1374
  - -0.0767
- name: obstacle_5
  appear: 0.0
  semi_axes:
  - 0.3443
  - 0.1885
  - 0.16
  orientation:
  - -0.579363
  - -0.154687
  - 0.800141
  - 0.013572
  center:
  - 0.0611
  - 0.8393
  - 0.1419
  velocity:
  - -0.1885
  - -0.3626
  - 0.0401

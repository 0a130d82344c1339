# sweep_11_0273 (avoidable, goal free, attractor, 4 obstacles, 4 moving): clearance -23.0 cm in hqp-dmp sweep --scenes 650 --seed 11
name: sweep_11_0273
description: 'hqp-dmp sweep scene 273 of seed 11: attractor, 4 obstacle(s), 4 moving'
duration: 12.0
initial_q:
- 0.488218
- -1.822306
- 1.365374
- -1.661076
- 0.658758
- 1.27673
mode: attractor
sim:
  mode: servo
goals:
- t: 0.2
  position:
  - -0.19662
  - 0.03766
  - 0.69364
obstacles:
- name: obstacle_0
  appear: 0.0
  center:
  - 0.339
  - -0.1008
  - 1.0098
  semi_axes:
  - 0.0647
  - 0.1616
  - 0.1171
  orientation:
  - 0.255549
  - -0.421393
  - 0.439487
  - 0.750982
  velocity:
  - -0.2366
  - 0.3437
  - -0.0469
- name: obstacle_1
  appear: 0.0
  center:
  - -0.1374
  - 0.6138
  - 0.2296
  semi_axes:
  - 0.2305
  - 0.2916
  - 0.1635
  orientation:
  - -0.132888
  - 0.120949
  - -0.666912
  - 0.723146
  velocity:
  - 0.0066
  - -0.1933
  - 0.1785
- name: obstacle_2
  appear: 0.0
  center:
  - -0.0072
  - 0.3085
  - 0.8928
  semi_axes:
  - 0.0534
  - 0.1915
  - 0.2273
  orientation:
  - -0.493036
  - 0.195052
  - -0.421562
  - 0.735633
  velocity:
  - 0.0232
  - -0.0564
  - 0.0265
- name: obstacle_3
  appear: 0.0
  center:
  - -0.0516
  - 0.187
  - 1.1671
  radius: 0.0637
  velocity:
  - 0.0392
  - 0.1006
  - -0.1442
expect:
  sweep:
    seed: 11
    index: 273
    goal_q:
    - 0.271092
    - -0.801234
    - -1.933593
    - -2.440288
    - 2.520912
    - -1.921007
    goal_inside: false

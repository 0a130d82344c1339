# config/stacks/table_4_4_smooth.yaml with long_hold 0 (the code path of main: no long-hold search).
# The package's default stack (hqp_dmp_ros/controller_node.py, config/controller.yaml, `make run`,
# launch/sim.launch.py). Table 4.4 for tracking a DMP trajectory (Section 6.3.3), with two options
# of the field task: the stream steers towards the movement's goal (/goal), not towards the
# tracked target, which sits just ahead of the end-effector and so never opens the angle of
# Fig. 4.18; and it is blended in and out over 0.5 s with the tracking law (Eq. 3.4), so that the
# equality switching on or off is no velocity step. It starts 0.3 m from the surface, early enough
# to keep the links clear of the avoidance constraints (no rebounds).
#
# Protected: tool0 and every link segment against every obstacle (Eqs. 3.11-3.12), with the
# braking bound and the latency of docs/latency_budget.md, so a link never reaches an obstacle
# because braking started too late; the joint limits (Eqs. 3.5-3.7); non-adjacent links against
# each other (self_avoidance, on the collision hulls the sim checks). Beyond the thesis, a last
# posture level keeps the joints from winding up: a joint more than pi from the rest posture is
# pulled back at 1 /s (inside it the level only damps, as the least-norm solution would).
#
# Beyond the thesis, a detour (hqp_controller/detour.py): once the arm has been reported blocked
# for 0.5 s at rest (joints within 0.3 rad, tool0 no 1 cm closer) short of a goal no obstacle
# occupies (a link held by an obstacle while tool0 is pulled at the goal, the arm folded against
# the pedestal), a joint-space path to a free configuration at the goal is planned (50 collision
# checks a tick, 5 cm from obstacles, 4 cm from the pedestal and the floor, 1.5 cm between links;
# hqp_controller/detour_planner.py) and followed at up to the joint speed limits, within half
# the acceleration limits, every level above the tracking level still in force.
#
# Beyond the thesis, a pinch escape (hqp_controller/pinch_escape.py): when the prediction or
# the hard avoidance level was infeasible on the last tick (two or three obstacles closing on a
# link from opposite sides, whose rows push it back and forth along the pinch axis), 27
# joint-space motions of the shoulder pan, shoulder lift and elbow ({-1, 0, +1} each at `speed`
# of the speed limits, within `ramp` of the acceleration limits, `hold` s, then braking) are
# checked against the obstacles' predicted motion every `step` s until `settle` s after they
# stop (capsules, pedestal, floor, hulls: hqp_controller/free_space.py). Only a pinch is
# escaped: braking to rest brings two obstacles within `clear` m of one link (or neighbouring
# ones) from opposite sides, closing at `closing` m/s at least. The motion of greatest least
# clearance, if it beats braking by `gain` m, is held as a level right below
# collision_avoidance until it has stopped (`switch_margin`: hysteresis at its end); one whose
# whole motion is certified clear of every surface (sampled every `step` s, the motion in
# between bounded, split down to `verify_step` s; checked again every `recheck` s) is ranked
# right below `verified_after` instead, above collision_avoidance, and followed exactly (below
# it, the infeasible hard rows took the joints it needed: seed 59's scene 338). The certificate
# holds for every obstacle motion within `deviation` m of the estimate, and every tick each
# obstacle as observed must lie inside that envelope: on the first tick one leaves it (turns,
# accelerates, its estimate or margin changes) the rest is certified again at once against the
# obstacles as now seen, and if that fails collision_avoidance gets its rank back for the rest
# of the escape. With no pinch, a collision_avoidance infeasible for `sustained` s (no escape
# held) has the candidates searched anyway, at most once every `sustained_every` s (the CPU
# bound; 0: never), and the first of the best `tries` certified clear is taken (never one not
# certified). Ranges:
# speed, ramp in (0, 1]; hold, step > 0 s; settle >= 0 s; gain, clear, closing (m/s),
# switch_margin and the margins >= 0 m; joints: distinct joint indices (3^J candidates);
# after_level and watch: level names; verified_after: a level name or '' (never above
# after_level); verify_step, recheck > 0 s; deviation >= 0 m; sustained, sustained_every >= 0 s;
# tries: a whole number >= 1.
name: table_4_4_smooth
detour: {after: 0.5, checks_per_tick: 50, max_checks: 20000, speed: 1.0, ramp: 0.5,
         obstacle_margin: 0.05, environment_margin: 0.04, self_margin: 0.015, horizon: 1.0,
         attempts: 2}
pinch_escape: {after_level: collision_avoidance, watch: [collision_avoidance, prediction],
               joints: [0, 1, 2], speed: 1.0, ramp: 1.0, hold: 0.6, step: 0.1, settle: 0.5,
               gain: 0.02, clear: 0.05, closing: 0.05, pinch_horizon: 3.0,
               switch_margin: 0.02,
               obstacle_margin: 0.02, environment_margin: 0.02, self_margin: 0.01,
               verified_after: self_avoidance, verify_step: 0.005, recheck: 0.2,
               deviation: 0.01, sustained: 0.0,
               sustained_every: 0.2, tries: 3, long_hold: 0.0}
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  # Non-adjacent links kept 1 cm apart on their collision hulls (hqp_controller/tasks/
  # self_avoidance.py): the forearm and the wrists otherwise fold into each other. A level of its
  # own above the obstacles: only the arm moves in these rows, so stopping the relative motion
  # always meets them, while moving obstacles can ask the level below for more than the
  # acceleration bounds give. Sharing that level, the self rows took their part of its least-
  # squares violation (seed 47's self contacts, bench/results/sweep_goals.md).
  - name: self_avoidance
    tasks:
      - {type: self_avoidance, safety_distance: 0.01, activation: 0.15}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.15}
      # The pedestal and the floor of config/environment.yaml. Links whose mesh never comes near a
      # shape though their capsule would (the UR10's upper arm and the pedestal) have no row
      # for it: the robot description's environment_excluded (exclude: robot).
      - {type: environment_avoidance, safety_distance: 0.02, activation: 0.15,
         exclude: robot}
  # Moving obstacles where they will be over the next 2.5 s (swept volumes,
  # docs/latency_budget.md): a link in an obstacle's path steps aside early, so two obstacles
  # closing from opposite sides no longer pinch it. 2.5 s, not 1 s: the upper arm's points near
  # the shoulder move at 0.06-0.25 m/s at most, and an obstacle crossing the space above the
  # shoulder is left only by lowering or turning the whole link in time (seed 67's scene 234).
  # A level of its own below the rows above, so that this early escape never costs them anything.
  - name: prediction
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.15, horizon: 2.5, present: false}
  - name: obstacle_avoidance
    tasks:
      # stall_time: a stream that brings tool0 no closer to the goal for 1 s (circling a cluster
      # of obstacles) is given up until tool0 gets closer on its own (FieldTask).
      - {type: field, kind: stream, gain: 0.1, danger_distance: 0.3, max_speed: 0.5,
         goal: movement, onset: 0.5, stall_time: 1.0}
  - name: tracking
    tasks:
      # Attractor mode: at 0.3 m/s as before, converging at 3 /s within 0.1 m of the goal (1 /s
      # within 0.3 m took 3.4 s from 0.3 m to 1 cm: runs ended still approaching). The option
      # attractor_frame: cylindrical (around the base column) is off: on seed 11 it reached no
      # goal the straight attractor missed and folded sweep_11_0002 onto itself (self contacts).
      - {type: reference, tracking_gain: 10.0, attractor_gain: 3.0, attractor_shape: combined,
         attractor_radius: 0.1}
  - name: posture
    tasks:
      # default: the robot description's rest posture (the UR10's [0, -1.5708, 0, -1.5708, 0, 0]).
      - {type: posture, gain: 1.0, q_rest: default, tolerance: 3.1416}

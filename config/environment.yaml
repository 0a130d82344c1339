# The static environment of the UR10, in base_link (m): what the simulation's arm can hit besides
# the obstacles of /obstacles. The one description of it: the controller's environment_avoidance
# task keeps every link capsule clear of these shapes, and ur10_sim_bridge.model builds the
# simulated floor and pedestal from this file (the floor's height sets where base_link sits).
# Shapes (hqp_controller.environment): cylinder (vertical, solid, flat ends), box (axis-aligned)
# and half_space (the solid side is normal . p < offset).
frame: base_link
shapes:
  # The column the arm stands on; its top is base_link's z = 0.
  - {name: pedestal, type: cylinder, center: [0.0, 0.0], radius: 0.08, z_min: -1.2, z_max: 0.0}
  # The floor, 1.2 m below base_link.
  - {name: floor, type: half_space, normal: [0.0, 0.0, 1.0], offset: -1.2}

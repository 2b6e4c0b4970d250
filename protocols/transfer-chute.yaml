# A belt-to-belt transfer chute (the seed's application, its last section; the seed gives no
# geometry, so this one is ours): the feed belt (+x) throws the ore against a hood, the ore
# slides down the hood onto an inclined spoon that turns it back (-x) and lays it on the
# receiving belt, which carries it away along -x. Coordinates in mm, z up. Plates are
# parallelograms: corner + s edge_u + t edge_v, 0 <= s, t <= 1; a plate with belt_speed_m_s is
# a conveyor moving along its edge_u.
name: belt-to-belt transfer chute
scene: chute
duration_s: 1.5
sample_interval_s: 0.01          # mass flows, hold-up and build-up are recorded this often
snapshot_interval_s: 0.1         # VTK snapshots and clusters
checkpoint_interval_s: 0.05
build_up_speed_m_s: 0.05         # a particle touching a plate slower than this is build-up
walls:
  # the chute's plates, not the ring shear cell's (whose cylinder walls the seed makes
  # frictionless): ore on steel liners mu 0.5 (wall friction angle 26.6 deg, below the
  # spoon's 35 deg: dry ore slides), ore on the belts the card's base friction (0.7).
  # Not in the seed; open choices, named here.
  plate_friction: 0.5
  adhesion_fraction: 0.0         # the card's: no adhesion of ore to steel unless set here
inflow:
  box_mm: [-260, -140, -60, 60, 608, 660]
  mass_rate_kg_s: 2.0
  velocity_m_s: [2.0, 0.0, 0.0]  # at the feed belt's speed
plates:
  - {name: feed-belt, corner_mm: [-400, -100, 600], edge_u_mm: [400, 0, 0], edge_v_mm: [0, 200, 0], belt_speed_m_s: 2.0}
  - {name: feed-skirt-left, corner_mm: [-300, -80, 600], edge_u_mm: [250, 0, 0], edge_v_mm: [0, 0, 80]}
  - {name: feed-skirt-right, corner_mm: [-300, 80, 600], edge_u_mm: [250, 0, 0], edge_v_mm: [0, 0, 80]}
  - {name: hood, corner_mm: [350, -200, 200], edge_u_mm: [0, 400, 0], edge_v_mm: [0, 0, 600]}
  - {name: spoon, corner_mm: [350, -200, 250], edge_u_mm: [0, 400, 0], edge_v_mm: [-300, 0, -210]}
  - {name: side-left, corner_mm: [-50, -200, 40], edge_u_mm: [450, 0, 0], edge_v_mm: [0, 0, 760]}
  - {name: side-right, corner_mm: [-50, 200, 40], edge_u_mm: [450, 0, 0], edge_v_mm: [0, 0, 760]}
  - {name: receiving-belt, corner_mm: [350, -250, 0], edge_u_mm: [-1250, 0, 0], edge_v_mm: [0, 500, 0], belt_speed_m_s: 2.5}
deletion_boxes_mm:
  - [-1300, -800, -400, 400, -100, 400]  # off the end of the receiving belt
  - [-2000, 2000, -1000, 1000, -500, -100]  # anything that falls below the belts
fidelities:
  # stiffness_scale multiplies k1, k2 and k_adh (the pull-off force per contact is kept; see
  # shearlab.fidelity); no error estimate has been measured for the chute yet
  quick: {stiffness_scale: 0.01, dt_safety: 0.5, duration_s: 1.2}
  standard: {stiffness_scale: 0.1, dt_safety: 0.5}
  fine: {stiffness_scale: 1.0, dt_safety: 0.5}

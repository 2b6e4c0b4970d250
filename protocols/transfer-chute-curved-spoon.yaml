# The transfer chute with a curved spoon given as a CAD part (an STL file): the same feed,
# hood, sides and belts as transfer-chute.yaml, the spoon a circular arc from the hood's foot
# (350, 250 mm in x-z) to above the receiving belt (50, 40 mm), leaving the hood at 55 deg
# and meeting the belt at 15 deg (the flat spoon: 35 deg throughout). 32 facets, made by
# parts/make_curved_spoon.py. The plates list replaces the base's whole (lists are not merged).
based_on: transfer-chute.yaml
name: belt-to-belt transfer chute, curved spoon (STL)
plates:
  - {name: feed-belt, corner_mm: [-400, -100, 600], edge_u_mm: [400, 0, 0], edge_v_mm: [0, 200, 0], belt_speed_m_s: 2.0}
  - {name: feed-skirt-left, corner_mm: [-300, -80, 600], edge_u_mm: [250, 0, 0], edge_v_mm: [0, 0, 80]}
  - {name: feed-skirt-right, corner_mm: [-300, 80, 600], edge_u_mm: [250, 0, 0], edge_v_mm: [0, 0, 80]}
  - {name: hood, corner_mm: [350, -200, 200], edge_u_mm: [0, 400, 0], edge_v_mm: [0, 0, 600]}
  - {name: spoon, stl: parts/curved-spoon.stl, stl_units: mm}
  - {name: side-left, corner_mm: [-50, -200, 40], edge_u_mm: [450, 0, 0], edge_v_mm: [0, 0, 760]}
  - {name: side-right, corner_mm: [-50, 200, 40], edge_u_mm: [450, 0, 0], edge_v_mm: [0, 0, 760]}
  - {name: receiving-belt, corner_mm: [350, -250, 0], edge_u_mm: [-1250, 0, 0], edge_v_mm: [0, 500, 0], belt_speed_m_s: 2.5}

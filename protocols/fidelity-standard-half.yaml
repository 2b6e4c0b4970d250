# standard-half: the standard rung's physics (cell radii, card stiffness, 20 mm/s) in a half
# of the standard cell, periodic in the angle: 10 of the 20 bars, about 2030 of the 4055
# copper-ore spheres, so about half a standard run's time. It sits between the 1/5 sector
# (standard-sector) and the whole ring, to measure whether a sector's difference from the
# whole ring shrinks as the sector widens (reports/study/copper-ore-8mc-pl-0.001-sector: two
# seeds, 5378 s each, against three whole-cell seeds: τc +1 ± 3 %, σc +7 ± 3 %, φlin +2.7 ±
# 1.1° steeper, φe +1.7 ± 1.4°; not shown equivalent).
name: standard-half
description: standard cell as a 1/2 sector (180°, periodic in the angle), card stiffness, 20 mm/s
cell:
  preset: standard
  sector_fraction: 1/2
stiffness_scale: 1.0
shear_velocity_mm_s: 20.0
dt_safety: 0.5
servo_speed_mm_s: 20.0
sample_displacement_mm: 0.1
steady_tolerance: 0.02

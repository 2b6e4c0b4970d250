# standard-sector: the standard rung's physics (cell radii, card stiffness, 20 mm/s) in a 1/5
# sector of the standard cell, periodic in the angle: 4 of the 20 bars, about 810 of the 4055
# copper-ore spheres, so about a fifth of a standard run's time. That a sector stands for the
# whole ring is measured by shearlab study with this rung below standard
# (reports/study/copper-ore-8mc-pl-0.001-sector: sector runs against whole-cell runs; three
# seeds, 2088 s each; φlin 2.6° flatter and σ1 8 % lower; not shown equivalent yet).
name: standard-sector
description: standard cell as a 1/5 sector (72°, periodic in the angle), card stiffness, 20 mm/s
cell:
  preset: standard
  sector_fraction: 1/5
stiffness_scale: 1.0
shear_velocity_mm_s: 20.0
dt_safety: 0.5
servo_speed_mm_s: 20.0
sample_displacement_mm: 0.1
steady_tolerance: 0.02

# standard-sector: the standard rung's physics (cell radii, card stiffness, 20 mm/s) in a 1/5
# sector of the standard cell, periodic in the angle: 4 of the 20 bars, about 810 of the 4055
# copper-ore spheres, so about a fifth of a standard run's time. That a sector stands for the
# whole ring is measured by shearlab study with this rung below standard
# (reports/study/copper-ore-8mc-pl-0.001-sector: three sector seeds, 2088 s each, against three
# whole-cell seeds: τc +2 ± 9 %, σc −1 ± 7 %, φlin −1.6 ± 1.6°, φe −1.4 ± 2.2°; inside the
# tolerances on τc and σc, the angles within their noise; not shown within 1°).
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

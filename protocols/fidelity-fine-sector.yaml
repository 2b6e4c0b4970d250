# fine-sector: the fine rung's physics (standard cell radii, card stiffness, 5 mm/s, dt_safety
# 0.25, 1 % steady-state tolerance) in a 1/5 sector of the standard cell, periodic in the
# angle: 4 of the 20 bars, about 810 of the 4055 copper-ore spheres. Against standard-sector
# (the same sector at 20 mm/s and dt_safety 0.5) it measures what standard's shear speed and
# time step cost, at a fifth of a whole fine run's time (reports/study/copper-ore-8mc-pl-0.001-fine-sector).
name: fine-sector
description: standard cell as a 1/5 sector (72°, periodic in the angle), card stiffness, 5 mm/s, dt_safety 0.25
cell:
  preset: standard
  sector_fraction: 1/5
stiffness_scale: 1.0
shear_velocity_mm_s: 5.0
dt_safety: 0.25
servo_speed_mm_s: 10.0
sample_displacement_mm: 0.05
steady_tolerance: 0.01

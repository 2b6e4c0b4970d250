# protocols/saved-preshear.yaml with a stricter steady-state test for the preshear: the trend
# over 5 windows of 2 mm (10 mm) instead of 3, the fidelity's tolerance unchanged. An
# experiment (bench/preshear_criterion.py: the loci whose top shear point lies above the
# preshear τ had stopped their preshear earlier, median 20 mm against 26 mm).
name: yield locus (points from one saved preshear; preshear steady over 5 windows)
test: yield_locus
mode: saved-preshear
sigma_pre_kpa: card
sigma_sh_fractions: [0.25, 0.4, 0.55, 0.7, 0.8]
stages:
  fill: {settle_speed_mm_s: 5.0, max_time_s: 1.0}
  consolidate: {tolerance: 0.02, max_time_s: 0.5}
  preshear: {window_mm: 2.0, windows: 5, min_displacement_mm: 6.0, max_displacement_mm: 40.0}
  unload: {relieve_fraction: 0.05, relax_time_s: 0.02}
  shear: {peak_drop: 0.03, plateau_mm: 2.0, max_displacement_mm: 15.0}

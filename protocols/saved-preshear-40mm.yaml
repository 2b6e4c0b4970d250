# saved-preshear.yaml with the preshear run to a fixed 40 mm instead of stopping at the first
# steady window after 6 mm. Why: at quick fidelity τ still creeps 1-2 % per 2 mm window where
# the steady test passes, runs stop between 10 and 40 mm, and τc rises with the stop
# displacement (+0.087 kPa/mm over 34 seeds of the 8 % mc calibration,
# reports/bench/preshear_creep.txt). A fixed displacement takes the stop point out of τc's
# scatter and shows how much the early stop lowers it. The steady test is still applied at
# 40 mm: a run whose τ is still changing there says so in its report.
name: yield locus (points from one saved preshear to 40 mm)
test: yield_locus
mode: saved-preshear
sigma_pre_kpa: card
sigma_sh_fractions: [0.25, 0.4, 0.55, 0.7, 0.8]
stages:
  fill: {settle_speed_mm_s: 5.0, max_time_s: 1.0}
  consolidate: {tolerance: 0.02, max_time_s: 0.5}
  preshear: {window_mm: 2.0, min_displacement_mm: 40.0, max_displacement_mm: 40.0}
  unload: {relieve_fraction: 0.05, relax_time_s: 0.02}
  shear: {peak_drop: 0.03, plateau_mm: 2.0, max_displacement_mm: 15.0}

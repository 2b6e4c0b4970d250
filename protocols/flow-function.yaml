# A flow function: one yield locus per consolidation stress (the faster saved-preshear variant
# of ASTM D6773 for each), the loci independent of each other (--jobs, --scheduler).
# The seed's consolidation stresses (38.7 and 54.8 kPa) lie inside the range.
name: flow function (saved-preshear loci)
test: flow_function
mode: saved-preshear
sigma_pre_kpa: [10.0, 20.0, 38.7, 54.8]
sigma_sh_fractions: [0.25, 0.4, 0.55, 0.7, 0.8]
stages:
  fill: {settle_speed_mm_s: 5.0, max_time_s: 1.0}
  consolidate: {tolerance: 0.02, max_time_s: 0.5}
  preshear: {window_mm: 2.0, min_displacement_mm: 6.0, max_displacement_mm: 40.0}
  unload: {relieve_fraction: 0.05, relax_time_s: 0.02}
  shear: {peak_drop: 0.03, plateau_mm: 2.0, max_displacement_mm: 15.0}

# Calibrated by shearlab calibrate from reports/hardening/copper-ore-8mc-plastic-limit-0.001.yaml against --target at quick fidelity.
# The calibration section is provenance; the simulation does not read it.
name: copper-ore-8mc-plastic-limit-0.001-calibrated
description: Copper ore Sample 1 at 8 % moisture content as spheres with the MEPA
  contact law (n = 3/2); values of the seed's Table 1, cohesive stiffness k_adh =
  5.93e8 N/m^1.5.
source: 'Seed paper (shared/seed/000_f12e91eb7b9262b7.txt), section 3.3 and Tables
  1 and 2; laboratory data: Jenike & Johanson flow property test Report 11040-1.'
particles:
  density_kg_m3: 2481.3
  youngs_modulus_gpa: 119.0
  poisson_ratio: 0.34
  size_distribution:
    kind: truncated_gaussian
    radius_mean_mm: 3.175
    radius_spread_fraction: 0.1
    radius_std_fraction: 0.1
    radius_min_mm: 2.85
    radius_max_mm: 3.49
contact:
  law: mepa
  n: 1.5
  k1_n_per_m_pow_n: 475000000.0
  k2_n_per_m_pow_n: 2370000000.0
  k_adh_n_per_m_pow_n: 513888959.856945
  kappa_t: 1.0
  restitution: 0.5
  static_friction: 0.35
  rolling_friction: 0.3
  rolling_damping: 0.3
  plastic_limit_fraction: 0.001
  filling_adhesion_fraction: 1.0
walls:
  wall_friction: 0.0
  base_friction: 0.7
  adhesion_fraction: 0.0
reference:
  source: 'Seed Table 2 and section 4: Jenike shear tester (Report 11040-1) and the
    seed''s DEM ring shear; consolidation stress of the simulations 38.7 kPa.'
  moisture_content_percent: 8.0
  consolidation_stress_kpa: 38.7
  jenike_internal_friction_deg: 46.7
  dem_internal_friction_deg: 44.8
  bulk_density_min_kg_m3: 1350.4
  bulk_density_max_kg_m3: 1797.3
  simulation_time_step_s: 1.0e-07
calibration:
  by: shearlab calibrate
  from_card: reports/hardening/copper-ore-8mc-plastic-limit-0.001.yaml
  target:
    source: --target
    sigma_pre_kpa: 38.7
    phi_e_deg: 46.7
  tolerances:
    angle_deg: 1.0
    relative: 0.1
  fidelity: quick
  converged: true
  residuals_search:
    phi_e_deg: 0.4042
  residuals_replica_mean:
    phi_e_deg: 0.2152
  final_point_mean_95:
    phi_e_deg:
    - 45.93
    - 47.9
  target_inside_final_interval:
    phi_e_deg: true
  parameters:
    k_adh:
      value: 513889000.0
      uncertainty: 158000000.0
      card_key: contact.k_adh_n_per_m_pow_n
  evaluations: 4
  final_from: line
  line_through_search_runs:
    value: 513900000.0
    low: 357400000.0
    high: 738800000.0
    slope: 31.74
    inside_runs: false
    runs: 18
  line_through_all_runs:
    value: 506400000.0
    low: 469000000.0
    high: 546700000.0
    slope: 31.04
    inside_runs: false
    runs: 96
  search_seeds:
  - 1
  - 2
  wall_time_s: 47450.5
  note: 'calibrated k_adh from the line through the 18 runs at the search''s points:
    5.139e+08 (95 % 3.574e+08 … 7.388e+08), the search''s best point 7.299e+08; the
    target phi_e_deg 46.7 lies inside the 95 % interval of the final point''s mean
    over 78 seeds, 45.93 … 47.9 (± 0.99: within ± the tolerance 1); the final point''s
    78 seeds scatter by sd 4.37 in phi_e_deg: a search point''s mean is within the
    tolerance of its noise with 20 seeds (--search-replicas 20); 40 of the final point''s
    78 loci have a shear point above their preshear τ (shear_tau_above_preshear),
    which puts φe high; without them φe 44.5'

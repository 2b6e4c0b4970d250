# Calibrated by shearlab calibrate from reports/hardening/copper-ore-5mc-plastic-limit-0.001.yaml against --target at quick fidelity.
# The calibration section is provenance; the simulation does not read it.
name: copper-ore-5mc-plastic-limit-0.001-calibrated
description: Copper ore Sample 1 at 5 % moisture content as spheres with the MEPA
  contact law (n = 3/2); values of the seed's Table 1, cohesive stiffness k_adh =
  3.56e8 N/m^1.5.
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
  k_adh_n_per_m_pow_n: 800889126.323408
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
    seed''s DEM ring shear; consolidation stress of the simulations 54.8 kPa.'
  moisture_content_percent: 5.0
  consolidation_stress_kpa: 54.8
  jenike_internal_friction_deg: 47.3
  dem_internal_friction_deg: 44.6
  bulk_density_min_kg_m3: 1042.8
  bulk_density_max_kg_m3: 1752.4
  simulation_time_step_s: 1.0e-07
calibration:
  by: shearlab calibrate
  from_card: reports/hardening/copper-ore-5mc-plastic-limit-0.001.yaml
  target:
    source: --target
    sigma_pre_kpa: 54.8
    phi_e_deg: 47.3
  tolerances:
    angle_deg: 1.0
    relative: 0.1
  fidelity: quick
  converged: true
  residuals_search:
    phi_e_deg: -0.7361
  residuals_replica_mean:
    phi_e_deg: -0.3276
  final_point_mean_95:
    phi_e_deg:
    - 46.04
    - 47.91
  target_inside_final_interval:
    phi_e_deg: true
  parameters:
    k_adh:
      value: 800889000.0
      uncertainty: 185000000.0
      card_key: contact.k_adh_n_per_m_pow_n
  evaluations: 2
  final_from: line
  line_through_search_runs:
    value: 800900000.0
    low: 628200000.0
    high: 1021000000.0
    slope: 30.86
    inside_runs: false
    runs: 14
  line_through_all_runs:
    value: 820200000.0
    low: 761600000.0
    high: 883300000.0
    slope: 29.42
    inside_runs: false
    runs: 116
  search_seeds:
  - 1
  - 2
  wall_time_s: 44888.7
  note: 'calibrated k_adh from the line through the 14 runs at the search''s points:
    8.009e+08 (95 % 6.282e+08 … 1.021e+09), the search''s best point 7.12e+08; the
    target phi_e_deg 47.3 lies inside the 95 % interval of the final point''s mean
    over 102 seeds, 46.04 … 47.91 (± 0.94: within ± the tolerance 1); the final point''s
    102 seeds scatter by sd 4.77 in phi_e_deg: a search point''s mean is within the
    tolerance of its noise with 23 seeds (--search-replicas 23); 43 of the final point''s
    102 loci have a shear point above their preshear τ (shear_tau_above_preshear),
    which puts φe high; without them φe 44.6'

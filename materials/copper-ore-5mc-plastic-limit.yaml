# The 5 % mc card of the seed's Table 1 with one addition not in the seed: Luding's plastic limit
# phi_f = 0.001 (delta_p <= phi_f 2R*), which holds the preshear steady (README, "A plastic limit stops it").
# The same card as reports/hardening/copper-ore-5mc-plastic-limit-0.001.yaml, whose runs are in reports/.
# Copper ore, Sample 1, 5 % moisture content: the seed's Table 1 (del Cid & Mustoe, "A discrete
# element analysis of cohesive granular bulk solid materials", ring shear simulations).
# Keys carry their unit; keys without a unit are dimensionless. Schema: shearlab/material.py.
#
# Stiffness units: the seed's Table 1 writes k1, k2 and k_adh in N/m, but with its n = 3/2
# (f = k delta^n) a coefficient k has the unit N/m^1.5; the keys say N/m^n.
name: copper-ore-5mc-plastic-limit
description: >-
  Copper ore Sample 1 at 5 % moisture content as spheres with the MEPA contact law (n = 3/2);
  values of the seed's Table 1, cohesive stiffness k_adh = 3.56e8 N/m^1.5.
source: >-
  Seed paper (shared/seed/000_f12e91eb7b9262b7.txt), section 3.3 and Tables 1 and 2;
  laboratory data: Jenike & Johanson flow property test Report 11040-1.

particles:
  density_kg_m3: 2481.3          # Table 1: particle density 2481.3 kg/m^3
  youngs_modulus_gpa: 119        # Table 1: Young's modulus 119 GPa
  poisson_ratio: 0.34            # Table 1: Poisson's ratio 0.34
  size_distribution:             # section 3.3: truncated Gaussian, mean 3.175 mm, +-10 %
    kind: truncated_gaussian
    radius_mean_mm: 3.175
    radius_spread_fraction: 0.10
    radius_std_fraction: 0.10    # not in the seed: sigma = 10 % of the mean (open choice)
    radius_min_mm: 2.85          # Table 1: particle radius [2.85-3.49] mm
    radius_max_mm: 3.49

contact:
  law: mepa
  n: 1.5                         # section 2: "a value of n = 3/2 is used"
  k1_n_per_m_pow_n: 4.75e8       # Table 1: loading spring stiffness 4.75e8 ("N/m"; N/m^1.5)
  k2_n_per_m_pow_n: 2.37e9       # Table 1: unloading spring stiffness 2.37e9 ("N/m"; N/m^1.5)
  k_adh_n_per_m_pow_n: 3.56e8    # Table 1: cohesive stiffness 3.56e8 ("N/m"; N/m^1.5), 15 % of k2
  kappa_t: 1.0                   # k_t = kappa n k1 delta_max^(n-1); the seed: "k_t set to k1"
  restitution: 0.5               # not in the seed (Table 1 gives no damping): open choice
  static_friction: 0.35          # Table 1: particle static friction 0.35
  rolling_friction: 0.3          # Table 1: particle rolling friction 0.3
  rolling_damping: 0.3           # not in the seed: type C rolling dashpot ratio (open choice)
  plastic_limit_fraction: 0.001        # not in the seed: Luding's cap on the plastic overlap, delta_p <= phi_f 2R*
  filling_adhesion_fraction: 1.0 # seed 3.3: k_adh "a percentage ... in the filling process",
                                 # percentage not given: the full k_adh (open choice)

walls:
  wall_friction: 0.0             # Table 1: wall friction 0.0 (inner and outer cylinders)
  base_friction: 0.7             # Table 1: base friction 0.7 (base and lid)
  adhesion_fraction: 0.0         # not in the seed: no adhesion to walls (open choice)

reference:                       # for comparison in reports; never used by the simulation
  source: >-
    Seed Table 2 and section 4: Jenike shear tester (Report 11040-1) and the seed's DEM ring
    shear; consolidation stress of the simulations 54.8 kPa.
  moisture_content_percent: 5
  consolidation_stress_kpa: 54.8     # section 4: consolidated at 54.8 kPa
  jenike_internal_friction_deg: 47.3 # Table 2: Jenike shear
  dem_internal_friction_deg: 44.6    # Table 2: DEM ring shear
  bulk_density_min_kg_m3: 1042.8      # section 3.1: lab bulk density 1042.8-1752.4 kg/m^3
  bulk_density_max_kg_m3: 1752.4      #   (range over the lab's stresses; not per stress)
  simulation_time_step_s: 1.0e-7     # Table 1: simulation time step

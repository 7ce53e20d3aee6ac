# Virtual tentacle (thesis ch. 4, tentacle_model/tentacle.py): every constant.
# Copy, edit for your own build, pass with --params. SI units; temperatures in °C.
# The springs are the thesis's larger ones (≈ 8 mm coil, 1.25 mm wire, ≈ 2 A steady,
# up to ≈ 6 A): a different spring from the bench's (§4.1); its transformation constants are
# the bench's earlier calibration until the tentacle's own are measured.
version: 2
sample_rate_hz: 100.0                 # firmware report rate (tentacle)

environment:
  ambient_c: 22.0

spring:
  wire_diameter_m: 1.25e-3
  coil_diameter_m: 8.0e-3
  active_coils: 10
  wire_length_m: 0.30                 # heated length incl. legs
  shear_modulus_austenite_pa: 28.0e9
  shear_modulus_martensite_pa: 14.5e9
  transformation_shear_strain: 0.0360
  detwinning_start_pa: 30.0e6
  detwinning_finish_pa: 90.0e6
  density_kg_m3: 6450.0
  specific_heat_j_kg_k: 837.0
  latent_heat_j_kg: 24200.0            # NiTi datasheet: 5.78 cal/g
  resistivity_austenite_ohm_m: 1.0e-6
  resistivity_martensite_ohm_m: 0.8e-6

transformation:
  austenite_start_c: 14.0
  austenite_finish_c: 42.0
  martensite_start_c: 31.0
  martensite_finish_c: 14.0
  stress_rate_pa_per_k: 15.0e6
  heating_shape: 1.5
  cooling_shape: 1.0
  grains: 256                         # ensemble size: 1/256 of the stroke per grain
  threshold_correlation: 0.9          # a grain's A and M quantiles: < 1 curves the minor loops' inner branches
  grain_seed: 7                       # draws the microstructure (fixed: the spring is the same spring)
  grain_switch_time_s: 0.02           # a grain past its threshold transforms in ~20 ms: athermal, heat-limited
  activation_width_c: 0.002           # barrier per kT under a threshold: frozen 0.08 K below it (athermal NiTi)

thermal:
  convection_factor: 3.7              # calibrated, not physical: the thesis's ≈ 2 A at a quarter duty (§4.3.2) keeps
                                      # the springs transforming only with ≈ 3.7x the still-air h (≈ 24 W/m²K
                                      # at +30 K for 1.25 mm wire); stands until the tentacle's wire lengths and
                                      # currents are measured
  convection_extension_gain_per_m: 3.0
  emissivity: 0.3
  extra_heat_capacity_j_k: 0.2        # crimps

supply:
  supply_v: 3.9                       # 1S Li-ion pack
  internal_resistance_ohm: 0.015
  circuit_resistance_ohm: 0.25

mosfet:                               # logic-level MOSFET driven at 3.3 V: R_ds(on) well above its 10 V rating
  on_resistance_ohm: 0.06
  heat_capacity_j_k: 0.6
  conductance_w_k: 0.025
  limit_c: 70.0                       # §4.3.2: the modules got this hot

sections:
  length_m: 0.06
  mass_kg: 0.030                      # 3D-printed section with its magnet, crimps and spring ends
  spring_arm_m: 0.008                 # small enough that the cold pair's stiffness stays below
                                      # gravity's near 0° (0° unstable, §4.3.1), and that at K_ff
                                      # the side holding the weight runs hotter (§4.3.2, fig. 4.6)
  preload_extension_m: 0.023          # cold springs sit on their detwinning plateau (≈ 5 N)
  joint_damping_nms: 0.004
  joint_limit_deg: 30.0
  coupling_arm_m: 0.002

hall:                                 # SS49E-like ratiometric sensor, small NdFeB magnet
  quiescent_v: 1.65
  sensitivity_v_per_mt: 0.014
  field_at_reference_mt: 30.0
  reference_distance_m: 0.008
  gap_m: 0.008                        # magnet distance at 0 rad
  lever_m: 0.004                      # d(θ) = gap − lever·sin θ: 6 … 10 mm over ±30°
  noise_v: 0.005
  supply_v: 3.3

simulation:
  thermal_step_s: 0.01
  mechanics_substeps: 5
  seed: 1

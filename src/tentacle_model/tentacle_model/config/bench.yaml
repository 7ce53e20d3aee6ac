# Virtual SMA test bench (thesis §2.4) — every constant of the plant.
# Copy this file, edit it for your own spring, and pass it with --params.
# SI units; temperatures in °C. Calibrated to the thesis's bench at 2.5 N:
# saturation ≈ 25 °C / ≈ 64 °C, 0 % duty → martensite, ≈ 15 % → austenite,
# ≈ 30 s thermal settling, strain ≈ 0.9–1.6 (eq. 2.18).
version: 2

environment:
  ambient_c: 22.0

spring:                               # nitinol coil spring
  wire_diameter_m: 0.5e-3
  coil_diameter_m: 3.0e-3             # mean coil diameter
  active_coils: 12
  wire_length_m: 0.14                 # heated length incl. legs (resistance, mass, convection)
  shear_modulus_austenite_pa: 28.0e9
  shear_modulus_martensite_pa: 14.5e9
  transformation_shear_strain: 0.0360 # effective gamma_L of detwinned martensite
  detwinning_start_pa: 30.0e6         # wire shear stress where detwinning starts
  detwinning_finish_pa: 90.0e6
  density_kg_m3: 6450.0
  specific_heat_j_kg_k: 837.0
  latent_heat_j_kg: 20000.0
  resistivity_austenite_ohm_m: 1.0e-6
  resistivity_martensite_ohm_m: 0.8e-6

transformation:                       # at zero stress; shifted by tau / stress_rate
  austenite_start_c: 14.0
  austenite_finish_c: 42.0
  martensite_start_c: 31.0
  martensite_finish_c: 14.0
  stress_rate_pa_per_k: 15.0e6        # Clausius–Clapeyron, wire shear stress per K
  heating_shape: 1.5                  # exponent of the cosine branches (1 = Liang–Rogers)
  cooling_shape: 1.0
  grains: 256                         # ensemble size: 1/256 of the stroke per grain
  threshold_correlation: 0.9          # a grain's A and M quantiles: < 1 curves the minor loops' inner branches
  grain_seed: 7                       # draws the microstructure (fixed: the spring is the same spring)
  grain_switch_time_s: 0.02           # a grain past its threshold transforms in ~20 ms: athermal, heat-limited
  activation_width_c: 0.002           # barrier per kT under a threshold: frozen 0.08 K below it (athermal NiTi)

thermal:
  convection_w_m2k: 150.0             # natural convection of the bare wire
  convection_extension_gain_per_m: 3.0  # hA grows as the coils open (eq. E.7)
  convection_exponent: 0.25           # natural convection: h ~ dT^0.25 (slow cooling tails)
  convection_reference_delta_k: 40.0  # temperature rise at which h = convection_w_m2k
  extra_heat_capacity_j_k: 0.27       # crimps, thermocouple bead

electrical:                           # 3 x Samsung INR18650-30Q in parallel
  cells_parallel: 3
  cell_capacity_ah: 3.0
  cell_internal_resistance_ohm: 0.045
  state_of_charge: 0.8
  circuit_resistance_ohm: 0.35        # wiring, contacts, MOSFET on-resistance
  open_circuit_voltage:               # [state of charge, V]
    - [0.00, 3.00]
    - [0.05, 3.30]
    - [0.10, 3.45]
    - [0.20, 3.55]
    - [0.40, 3.68]
    - [0.60, 3.80]
    - [0.80, 3.98]
    - [0.90, 4.08]
    - [1.00, 4.20]

mechanics:
  wheel_radius_m: 0.025               # encoder wheel (eq. 2.25)
  wheel_inertia_kg_m2: 2.0e-5
  damping_n_s_m: 5.0

load:
  mode: mass                          # mass: hanging weight; motor: ODrive torque on the spool
  force_n: 2.5
  motor_spool_radius_m: 0.02
  motor_inertia_kg_m2: 5.0e-5
  motor_torque_limit_nm: 0.2

strain:                               # eq. 2.18
  l0_m: 0.040                         # spring length at saturated austenite
  max_extension_m: 0.064
  calibration_load_n: 2.5             # load at which the encoder was zeroed in austenite

sensors:
  sample_rate_hz: 40.0                # firmware report rate (bench)
  encoder_counts_per_rev: 8192
  thermocouple_time_constant_s: 1.5   # bead wrapped on the wire, no paste
  thermocouple_rate_hz: 10.0          # KMeter
  thermocouple_resolution_c: 0.25
  thermocouple_noise_c: 0.25
  thermocouple_drift_bias_c_per_a: 0.3
  thermocouple_drift_swing_c: 0.8
  thermocouple_drift_period_s: 90.0
  thermocouple_drift_time_constant_s: 10.0
  thermocouple_average_samples: 25    # firmware running average (eq. 2.27)
  current_noise_a: 0.047              # ACS712 after the 2000-sample average
  current_resolution_a: 0.0044        # 12-bit ADC at 185 mV/A
  battery_noise_v: 0.003
  battery_resolution_v: 0.001         # 12-bit ADC behind the 83.5k/309k divider

simulation:
  substep_s: 0.01
  seed: 1

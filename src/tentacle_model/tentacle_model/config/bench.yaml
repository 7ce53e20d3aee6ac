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
  latent_heat_j_kg: 24200.0            # NiTi datasheet: 5.78 cal/g
  resistivity_austenite_ohm_m: 1.0e-6     # Dynalloy, Technical Characteristics of Flexinol (F1140 Rev I.2): 100 uOhm cm
  resistivity_martensite_ohm_m: 0.8e-6    # the same datasheet: 80 uOhm cm
  # Each phase's resistivity rises linearly with temperature. Dynalloy gives no coefficient; these
  # are the Müller–Achenbach–Seelecke wire model's, as Saarland University's chair of
  # unconventional actuators parameterised it for a 76 um Flexinol wire (public Simulink model,
  # 2014; the resistance law of Furst & Seelecke, J. Intell. Mater. Syst. Struct. 23, 2012), the
  # only per-phase values found. That model puts martensite above austenite (1.02 vs 0.89 uOhm m),
  # the reverse of the datasheet's pair kept above: the sign of the phase step is not settled by
  # the sources, its size (10..25 %) is.
  resistivity_coefficient_austenite_per_k: 2.0e-4
  resistivity_coefficient_martensite_per_k: 3.0e-4
  resistivity_reference_c: 20.0           # that model's reference, 293 K
  # No R-phase: Flexinol's datasheet lists none, and no source found gives its resistivity for this
  # alloy (in NiTi that has one, the R-phase raises rho on cooling before martensite forms).

transformation:                       # at zero stress; under load shifted up by tau / stress_rate (2.5 N: +10.2 K)
  # Under 2.5 N the heating branch runs 26 -> 62 degC and the cooling branch 48 -> 26.5 degC: the thesis's
  # Preisach domain 25..64 degC (§3.2.1) holds both, and E.2's 0 % duty gives martensite at 22 degC under
  # every load from 1.5 N (Mf there: 22.4). Flexinol's measured loop, ~20 K wide at mid-stroke, cannot fit
  # in that domain with those cold states; this one is ~7 K wide.
  austenite_start_c: 15.8
  austenite_finish_c: 51.8
  martensite_start_c: 37.8
  martensite_finish_c: 16.3
  stress_rate_pa_per_k: 15.0e6        # Clausius–Clapeyron in shear: E.2's 0..15 % duty saturates the spring at every
                                      # load 1.5..3.0 N, so the shift is <= ~4 K/N (Flexinol wire, 7.8 MPa/K tensile
                                      # = 4.5 in shear, would shift 13.6 K/N)
  heating_shape: 1.0                  # Liang–Rogers cosine branches
  cooling_shape: 1.0
  grains: 256                         # ensemble size: 1/256 of the stroke per grain
  threshold_correlation: 0.9          # a grain's A and M quantiles: < 1 curves the minor loops' inner branches
  grain_seed: 7                       # draws the microstructure (fixed: the spring is the same spring)
  grain_switch_time_s: 0.02           # a grain past its threshold transforms in ~20 ms: athermal, heat-limited
  activation_width_c: 0.002           # barrier per kT under a threshold: frozen 0.08 K below it (athermal NiTi)

thermal:                              # heat leaves by still air: Churchill–Chu + radiation (sma.still_air_h_w_m2k)
  convection_factor: 2.5              # calibrated to E.2 (settled ≈ 30 s after a 0.75 % step): the bench loses heat
                                      # 2.5x faster than a lone straight wire in still air (≈ 42 W/m²K at +40 K) would,
                                      # and with it fig. 3.15's 3.0 A is in reach; the thesis's step-down and falling sine
                                      # ask for less (benchmarks/cooling_fidelity.py holds each loss against the figures)
  convection_extension_gain_per_m: 3.0  # hA grows as the coils open (eq. E.7)
  emissivity: 0.3                     # oxidised NiTi wire (measured NiTi: ≈ 0.1 polished … 0.6 rough): ≈ 2 W/m²K
  extra_heat_capacity_j_k: 0.0        # only the wire is heated: the bead is ≈ 1 mg, the crimps stay near ambient

electrical:                           # 3 x Samsung INR18650-30Q in parallel
  cells_parallel: 3
  cell_capacity_ah: 3.0
  cell_internal_resistance_ohm: 0.045
  state_of_charge: 0.8
  circuit_resistance_ohm: 0.60        # wiring, contacts, MOSFETs: calibrated to fig. 2.17a (6.1 % duty -> 40.7 degC)
  circuit_temperature_coefficient_per_k: 0.00393  # annealed copper (IEC 60028); contacts and the MOSFET's R_on taken as it
  circuit_reference_c: 22.0           # the room of that calibration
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
  # The PWM pickup: App. D (fig. D.3) shows a slow oscillatory drift at constant duty, and §3.3.2
  # that it appears only while the PWM runs and disappears once it stops. The text gives no size,
  # period or relaxation time: the four values below are assumptions of the figure's order, not
  # measurements (the thermal model's probes measure the bias back: identify-thermal).
  thermocouple_drift_bias_c_per_a: 0.3
  thermocouple_drift_swing_c: 0.8
  thermocouple_drift_period_s: 90.0
  thermocouple_drift_time_constant_s: 10.0
  current_noise_a: 0.047              # one ACS712 reading (fig. 2.17b: sigma 0.0468 A at 0 A)
  # Its zero-current offset: fig. 2.17b's mean of 100 readings at 0 A, 5.44 mA (± 4.7 mA, the
  # mean's standard error). Beside a 0.1 % probe's 3.4 mA it is the larger part of the reading.
  current_offset_a: 0.00544

simulation:
  substep_s: 0.01
  seed: 1

# The bench under the feedforward-feedback cascade (thesis §3.5, fig. 3.13): the
# bench_pid graph plus preisach_server, with bench_ffb in place of bench_pid.
/**/mock_driver:
  ros__parameters:
    profile: bench
    params_file: ""          # plant parameter YAML; "" = tentacle_model's config/bench.yaml
    rate_factor: 1.0         # 1.0 = real time; > 1 publishes /clock (others: use_sim_time)
    # Full duty is allowed because three layers stop it short of 85 degC, each on its own: the
    # controller's heating cap (its thermal observer, 69 degC), and the drivers' and firmware's
    # overheat cut (the firmware's on the lag-compensated wire estimate, latched until
    # ~/reset_overheat). The fault matrix's duty rows hold a constant 1.0 against the last two.
    duty_max: [1.0]
    command_timeout_s: 0.5
    overheat_c: 80.0

/**/serial_driver:             # driver:=serial_driver, the Teensy on the bench
  ros__parameters:
    profile: bench
    port: auto
    duty_max: [1.0]          # as mock_driver's above
    command_timeout_s: 0.5
    overheat_c: 80.0

/**/preisach_server:
  ros__parameters:
    model_file: ""           # ./tentacle identify … --out MODEL
    # load_n: 2.5            # default: the model's first load

/**/bench_ffb:
  ros__parameters:
    # strain loop -> T_fb (K)
    strain_p: 300.0          # tuned in process on the least-squares model: the 120 s sine's RMSE falls as it rises to ~400,
                             # incremental steps settle alike from 300 (100: the first step 6x the others)
    strain_i: 50.0
    strain_d: 0.0
    strain_limit_c: 15.0
    strain_i_limit_c: 10.0
    # temperature loop -> duty (Appendix C)
    temperature_p: 0.05
    temperature_i: 0.02
    duty_max: 1.0            # brief full duty: the thermal observer's cap keeps the wire below 69 degC
    temperature_source: observer   # or thermocouple (the thesis's)
    # feedforward rules
    feedback_window_c: 1.0
    rearm_step: 0.02
    conditional_update: false
    bias_time_constant_s: 2.0
    preview_s: 2.0
    preview_max_rate: 0.05
    falling_lead_s: 0.0      # heat off early on a falling reference (tentacle_control.coasting; 0 = off) ...
    falling_lead_excess_k: 4.0   # ... the full lead within 4 K of ambient, shrinking as 1/excess above
    service_timeout_s: 0.5
    # fallback PID while the model service is missing (bench_pid's gains)
    p: 3.0
    i: 0.5
    d: 0.3
    u_clamp_max: 0.5
    u_clamp_min: 0.0
    i_clamp_max: 0.5
    i_clamp_min: -0.5
    antiwindup_strategy: conditional_integration
    rate_hz: 40.0
    channel: 0
    # thermal protection (every bench controller has it)
    thermal_protection: true
    thermal_model_file: ""   # "" = the shipped virtual-bench thermal model
    temperature_limit_c: 69.0

/**/reference_generator:
  ros__parameters:
    reference: "sine:1.25:0.25:120"
    lead_s: 30.0
    hold_s: 240.0
    rate_hz: 10.0

/**/recorder:
  ros__parameters:
    output: "bench_ffb_bag"

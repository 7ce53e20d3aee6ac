# The bench under the gain-scheduled PID (thesis §3.6): the bench_pid graph with bench_gs,
# whose gains apply where the model's d(strain)/dT equals slope_reference.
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

/**/bench_gs:
  ros__parameters:
    model_file: ""          # ./tentacle identify … --out MODEL
    slope_reference: 0.04
    gain_min: 0.3
    gain_max: 4.0
    standby_margin_c: 2.0    # pre-heat below the heating onset while fully martensite (0 = off)
    standby_gain: 0.1
    falling_lead_s: 0.0      # heat off early on a falling reference (tentacle_control.coasting; 0 = off: on the
                             # least-squares model the schedule tracks the falling sine closer without it)
    p: 12.0
    i: 1.5
    d: 0.5
    u_clamp_max: 1.0          # brief full duty: the thermal observer's cap keeps the wire below 69 degC
    u_clamp_min: 0.0
    i_clamp_max: 0.5
    i_clamp_min: -0.5
    antiwindup_strategy: conditional_integration
    tracking_time_constant: 0.0
    error_deadband: 0.0
    rate_hz: 40.0
    channel: 0

/**/reference_generator:
  ros__parameters:
    reference: "step:1.0:1.5"
    lead_s: 30.0
    hold_s: 30.0
    rate_hz: 10.0            # piecewise-constant references need no more

/**/recorder:
  ros__parameters:
    output: "bench_gs_bag"

# The bench under PID (thesis §3.4): parameters of every node the demo and
# bench_pid.launch.py start. Gains as tuned on the virtual bench at 2.5 N.
/**/mock_driver:
  ros__parameters:
    profile: bench
    params_file: ""          # plant parameter YAML; "" = tentacle_model's config/bench.yaml
    rate_factor: 1.0         # 1.0 = real time; > 1 publishes /clock (others: use_sim_time)
    duty_max: [0.5]
    command_timeout_s: 0.5
    overheat_c: 80.0

/**/serial_driver:             # driver:=serial_driver, the Teensy on the bench
  ros__parameters:
    profile: bench
    port: auto
    duty_max: [0.5]
    command_timeout_s: 0.5
    overheat_c: 80.0

/**/bench_pid:
  ros__parameters:
    p: 3.0
    i: 0.5
    d: 0.3
    u_clamp_max: 0.5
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
    output: "bench_pid_bag"

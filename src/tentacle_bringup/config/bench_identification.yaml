# The bench's identification campaigns (thesis §3.2, Appendices D and E): the driver,
# program_player and the recorder, as bench_identification.launch.py and
# `./tentacle experiment forc --driver mock|serial` start them. A program starts when a goal
# reaches program_player's action (bench/run_program); the driver's limits are the bench's.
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

/**/program_player:
  ros__parameters:
    channel: 0
    stale_after_s: 5.0       # no sample for this long (wall time): the program ends, heater at 0

/**/recorder:
  ros__parameters:
    output: "identification_bag"

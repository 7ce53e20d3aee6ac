# The tentacle under six axis controllers (thesis ch. 4): every node's parameters.
# `./tentacle experiment tentacle` and tentacle.launch.py start mock_driver (or
# serial_driver), six axis_controller processes named <axis>_controller, the reference
# generator and the recorder from this file. Per-axis sections may override the shared
# gains and the channel map (channel_a: spring A, driven at K_ff + u).
/**/mock_driver:
  ros__parameters:
    profile: tentacle
    params_file: ""            # "" = tentacle_model's config/tentacle.yaml
    duty_max: [1.0]            # the driver's per-channel ceiling (one value: all twelve)
    command_timeout_s: 0.5

/**/serial_driver:
  ros__parameters:
    profile: tentacle
    port: auto
    hall_calibration_file: ""  # yours (./tentacle calibrate-hall); 'virtual': the virtual tentacle's
    duty_max: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]

# The thesis's PID (§4.2): gains tuned like the thesis's (P and I fairly high for the
# sines, D and K_ff low because higher values overheated the MOSFETs). At P 2.5 the first
# incremental step overshot 7° and x2, x3 had not settled by the end of its 30 s hold.
pid:
  ros__parameters:
    controller: pid
    p: 5.0                     # duty per rad
    i: 1.0                     # duty per rad s
    d: 0.05                    # duty per rad/s
    k_ff: 0.15                 # low, as the thesis's had to be (§4.3.2)
    error_deadband: 0.0087     # rad (0.5°): no integration inside the Hall calibration's residual
    duty_max: 0.8
    u_clamp_max: 0.8
    u_clamp_min: -0.8
    i_clamp_max: 0.8
    i_clamp_min: -0.8
    antiwindup_strategy: conditional_integration
    rate_hz: 40.0

# Beyond the thesis: the same law with a thermal guard on every wire and MOSFET (from
# tentacle_control's config/tentacle_guard.yaml, never the plant's constants), which lets P, I
# and D be higher (D 60x: the damping the thesis could not afford, §4.3.2), K_ff stiffen the
# pairs and the duty reach 100 % without a MOSFET-limit event. Tuned in-process on conical:20:60
# (tentacle_experiments.tentacle_inprocess), D with a share of the commands late, as a loaded
# machine's graph delivers them: less D lets a late command snap a pair from stop to stop
# (benchmarks/tentacle_robustness.py).
recommended:
  ros__parameters:
    controller: recommended
    p: 16.0
    i: 8.0
    d: 3.0
    k_ff: 0.25
    error_deadband: 0.0087
    duty_max: 1.0
    u_clamp_max: 1.0
    u_clamp_min: -1.0
    i_clamp_max: 1.0
    i_clamp_min: -1.0
    antiwindup_strategy: conditional_integration
    rate_hz: 40.0
    start_warm_s: 90.0         # gentle start: three of the wires' ~30 s time constants at K_ff, PID held
    wire_limit_c: 75.0         # austenite saturation under the pair's load + margin
    mosfet_limit_c: 65.0       # the plant counts a MOSFET-limit event at 70
    guard_settle_s: 2.0

# Each axis steps at its own phase of the 40 Hz period (schedule_phase, default i/6 for axis
# i), so that one joint_states sample wakes two or three controllers, not all six.
# Per-axis overrides go in <axis>_controller sections, for example a board wired differently:
# x3_controller:
#   ros__parameters:
#     channel_a: 5
#     channel_b: 4

/**/reference_generator:
  ros__parameters:
    target: tentacle
    reference: "conical:20:60"
    lead_s: 120.0              # the springs reach K_ff's steady temperature first
    hold_s: 120.0
    rate_hz: 40.0

/**/recorder:
  ros__parameters:
    output: ""

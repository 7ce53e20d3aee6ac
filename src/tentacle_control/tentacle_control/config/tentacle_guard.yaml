# What the tentacle's `recommended` axis controllers' thermal guard knows of one channel
# (tentacle_control.thermal_guards.ChannelGuardModel): facts a user measures on their own build
# and a thermal model identified from bench bags of one of its springs. Never the plant's file.
version: 1
# A tentacle has no thermocouple: one of its springs was measured on the bench, at its preload,
# and identified (the commands are in the file's "bags").
thermal_model: thermal_tentacle_spring.json
bench_circuit_resistance_ohm: 0.60    # the bench's wiring and MOSFET, measured (its U I heated both)
supply_v: 3.9                         # the 1S pack, measured at rest
wire_resistance_ohm: 0.245            # one spring hot (austenite), measured at its leads
circuit_resistance_ohm: 0.25          # wiring and contacts per channel, measured
mosfet:                               # the PWM module's MOSFET at the 3.3 V gate drive
  on_resistance_ohm: 0.06             # measured: well above its 10 V datasheet rating
  heat_capacity_j_k: 0.6              # package and board copper, estimated
  conductance_w_k: 0.025              # to ambient (40 K/W, the datasheet's junction-to-ambient order)

# Virtual tentacle, first cut (tentacle_model/tentacle.py): six axes, each an
# antagonistic pair of the bench's springs (config/bench.yaml), and a Hall sensor per axis.
version: 1
arm_m: 0.023                 # springs act 23 mm from the joint: a full stroke is ~30°
joint_limit_deg: 30.0        # the thesis's mechanical range
spring_preload_n: 2.5        # each spring works against this load
sample_rate_hz: 100.0        # firmware report rate (tentacle)
hall:                        # SS49E-like ratiometric sensor, small NdFeB magnet
  quiescent_v: 1.65
  sensitivity_v_per_mt: 0.014
  field_at_reference_mt: 30.0
  reference_distance_m: 0.008
  gap_m: 0.008               # magnet distance at 0 rad
  lever_m: 0.004             # d(θ) = gap − lever·sin θ: 6 … 10 mm over ±30°
  noise_v: 0.005
  supply_v: 3.3

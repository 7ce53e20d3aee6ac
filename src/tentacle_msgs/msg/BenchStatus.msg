# One control step of a bench controller (bench_pid, bench_gs, bench_ffb).
# header.stamp is the stamp of the strain sample the step answered, so a bag's
# tracking error can be computed on device time, whatever the recorder's lag.
std_msgs/Header header
# which controller: pid, gs, ffb
string controller
# the strain reference in force at this step and the measured strain (eq. 2.18)
float64 reference
float64 strain
# the controller's duty, and what the heating cap let through (0..1)
float64 duty_requested
float64 duty
bool capped
# the thermal observer's wire temperature estimate, degC (NaN when protection is off)
float64 temperature_estimate_c
# bench_ffb: feedforward and setpoint temperature, degC (NaN otherwise)
float64 feedforward_c
float64 setpoint_c
# bench_gs: the gain schedule's factor (NaN otherwise)
float64 gain_factor
# wall time of this step's computation (control law + heating cap), s
float64 compute_time_s

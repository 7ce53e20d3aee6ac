# PWM duty-cycle command (on /duty_cycle) or the duty a device really applied
# (on /duty_cycle/applied). channels[i] is driven at duty[i]; both arrays have
# the same length. duty is a fraction of the PWM period, 0..1.
std_msgs/Header header
uint8[] channels
float32[] duty

# PWM duty-cycle command (on /duty_cycle) or the duty a device really applied
# (on /duty_cycle/applied). channels[i] is driven at duty[i]; both arrays have
# the same length. duty is a fraction of the PWM period, 0..1.
# header.stamp: on a command, the stamp of the sample it answers; on applied, the sample's.
std_msgs/Header header
uint8[] channels
float32[] duty
# the node that sent the command (its fully qualified name): the drivers let one sender own a
# channel at a time and refuse a command that names none. Empty on /duty_cycle/applied.
string sender

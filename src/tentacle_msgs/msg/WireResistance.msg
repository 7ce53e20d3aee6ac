# A heater channel's resistance as the firmware measures it in the PWM's on-phase
# (firmware/PROTOCOL.md "Self-sensing"): the battery voltage over the current, both sampled while
# the channel conducts, so it holds everything between the sense points (on the bench the pack's
# terminals: the wire, its leads, contacts and MOSFET).
# header.stamp: the device time of the sample period it closes, mapped to ROS time as the samples'.
std_msgs/Header header
# the heater channel
uint8 channel
# ohm
float64 resistance
# ohm^2: the estimate's variance (the square of its standard error over the period's pairs)
float64 variance
# on-phase (current, voltage) pairs behind it
uint32 samples

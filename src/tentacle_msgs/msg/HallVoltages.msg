# The tentacle's Hall sensor outputs after the firmware's running average (thesis §4.2.2),
# one per joint axis; ./tentacle calibrate-hall maps them to joint angles.
# header.stamp: the time the firmware sampled them.
std_msgs/Header header
# joint axis of each sensor: x1 y1 x2 y2 x3 y3
string[] axis
# filtered sensor output, V (the ADC's 0..3.3 V range)
float64[] voltage

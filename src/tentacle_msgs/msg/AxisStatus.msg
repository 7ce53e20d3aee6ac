# State of one antagonistic axis controller (thesis eq. 4.1-4.2):
#   duty_a = clamp(K_ff + u_pid), duty_b = clamp(K_ff - u_pid).
# header.stamp is the stamp of the joint sample the command was computed from.
std_msgs/Header header
# axis name: x1 y1 x2 y2 x3 y3
string axis
# reference and measured joint angle, rad
float64 reference
float64 measured
# reference - measured, rad
float64 error
# PID output before the antagonistic mapping, duty fraction
float64 u_pid
# applied channels and duties (0..1)
uint8 channel_a
uint8 channel_b
float32 duty_a
float32 duty_b
# true while either duty was clamped
bool saturated

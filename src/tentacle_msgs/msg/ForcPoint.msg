# One point of the firmware's FORC automation (PROTOCOL.md "FORC automation (Appendix D)"),
# sent at the end of each hold: the reversal temperature alpha', the hold's beta' (beta' =
# alpha' for the hold at alpha' itself), and what the device measured there.
# header.stamp: the device time of the point, mapped to ROS time as the samples' are.
std_msgs/Header header
# the point's number within the sequence, from 0
uint32 index
# degC
float64 alpha_c
float64 beta_c
# the firmware's filtered thermocouple reading at the hold's end, degC
float64 temperature_c
# thesis eq. 2.18, from the encoder count at the hold's end
float64 strain

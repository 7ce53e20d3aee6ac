# Actuator strain on the bench, thesis eq. 2.18:
#   strain = (max_extension - u(x)) / L0, rising with temperature.
# header.stamp is the time the firmware sampled the encoder.
std_msgs/Header header
# dimensionless
float64 strain
# u(x): displacement from the saturated-austenite reference, m
float64 displacement_m

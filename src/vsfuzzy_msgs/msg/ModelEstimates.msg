# The controller's online estimates of the model parameters it identifies, published on
# `model_estimates` every sample while identification is on (stamp = the sample answered).

std_msgs/Header header       # stamp = the sample answered (the stamp of its joint_states)
string mode                  # "payload" or "payload_friction"
string[] name                # the parameters, e.g. payload_mass, payload_inertia, coulomb_1,
                             # coulomb_2, viscous_1, viscous_2
float64[] value              # the estimates, SI units: kg, kg*m^2, N*m, N*m*s/rad
float64[] nominal            # the model's value of each (what the feedforward assumes without
                             # identification)
float64[] covariance         # row-major n x n covariance of the estimates, same units squared
bool updating                # false while the motion does not excite the parameters (held)
uint32 updates               # samples that updated the estimates since the last reset

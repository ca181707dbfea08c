# The desired joint accelerations of one control sample, published by the planner beside
# joint_reference (the same stamp), so that a controller can add the model's feedforward.

std_msgs/Header header   # stamp: the sample, exactly joint_reference's stamp
string[] name            # joint names, as in joint_reference
float64[] acceleration   # [rad/s^2] the mean over [stamp, stamp + T]: (omega_d(k+1) - omega_d(k)) / T

# An external force applied at the tip of the upper link, in the base frame, for a duration.
# The simulator maps it to joint torques through the Jacobian transpose.

std_msgs/Header header              # stamp = when the force starts (sim time); zero = at once
geometry_msgs/Vector3 force         # [N]; z is ignored (planar arm)
float64 duration                    # [s], > 0

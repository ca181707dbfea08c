# An external force at the tip of the upper link, for a duration.
# The simulator maps it to joint torques through the Jacobian transpose.

uint8 FRAME_BASE = 0        # force.x, force.y in the base frame
uint8 FRAME_LINK = 1        # force.x along the upper link (away from the elbow), force.y perpendicular
                            # to it (counter-clockwise); the force turns with the arm

std_msgs/Header header              # stamp = when the force starts (sim time); zero = at once
geometry_msgs/Vector3 force         # [N]; z is ignored (planar arm)
uint8 frame                         # FRAME_BASE or FRAME_LINK
float64 duration                    # [s], > 0

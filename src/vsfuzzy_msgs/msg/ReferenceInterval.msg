# The desired trajectory inside one zero-order-hold interval [stamp, stamp + T], published by the
# planner on `reference_interval` beside joint_reference (the same stamp), as quadrature nodes: the
# mean over the interval of a function f of the desired state (the inverse dynamics, a regressor) is
#
#     sum_i weight[i] * f(position_i, velocity_i, acceleration_i)
#
# The nodes are Gauss-Legendre points of each piece of the interval between the breakpoints of the
# desired acceleration (an LSPB blend's start or end), so a step of the acceleration inside the
# interval is integrated, not sampled.

std_msgs/Header header       # stamp: the sample, exactly joint_reference's stamp
string[] name                # joint names, as in joint_reference (n joints)
float64 duration             # T [s], the interval's length (the sample time)
float64[] time               # [s] each node's time after stamp, in [0, T] (m nodes)
float64[] weight             # [-] each node's weight; the weights sum to 1
float64[] position           # [rad] node-major, m * n values: position[i * n + j] is joint j at node i
float64[] velocity           # [rad/s] node-major
float64[] acceleration       # [rad/s^2] node-major

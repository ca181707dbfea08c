# Diagnostics of one control step, published on `controller_state`.

std_msgs/Header header          # stamp = the sample answered (the stamp of its joint_states)
string controller               # "vsfuzzy", "fuzzy_pd" or "pid"
JointControlState[] joints      # one entry per controlled joint, in command order
float64 compute_time            # wall time spent in the control law for this sample [s]
uint32 rejected_inputs          # malformed joint_states / joint_reference messages rejected so far

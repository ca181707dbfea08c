# The controller's view of one joint at one sample.

uint8 MODE_PD = 0       # transient: two-input fuzzy PD (or the PID baseline's proportional phase)
uint8 MODE_PID = 1      # steady state detected: three-input fuzzy PID, the error integral is running

string name             # joint name, as in sensor_msgs/JointState
uint8 mode              # MODE_PD or MODE_PID (soft switching: MODE_PID when the membership is >= 0.5)
float64 steady_state_membership   # mu of "steady state" in [0, 1]: 0 or 1 with crisp switching,
                                  # the blend U = (1 - mu) U_PD + mu U_PID with soft switching [-]

float64 reference_position   # theta_d [rad]
float64 reference_velocity   # theta_dot_d [rad/s]
float64 measured_position    # theta [rad], as the law used it (the reading's middle when
                             # resolver.unbiased, the observer's estimate with observer.mode: model)
float64 measured_velocity    # theta_dot [rad/s], as the law used it

float64 error                # e = theta_d - theta [rad]
float64 error_rate           # e_dot = (e(k) - e(k-1)) / T [rad/s]
float64 error_integral       # sum of e*T since the steady-state flag turned on [rad*s]

float64 scaled_error            # E, e scaled by Table 1 and clipped to [-1, 1] [-]
float64 scaled_error_rate       # DE [-]
float64 scaled_error_integral   # SE [-]
float64 output                  # U, the normalised controller output in [-1, 1] [-]

float64 torque               # commanded torque after saturation [N*m]
bool saturated               # true when the unsaturated torque exceeded the motor limit

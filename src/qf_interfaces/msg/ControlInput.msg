# The control vector of the paper (eq. 3), from an agent to its plant.

# stamp: when the control was computed (agent clock)
std_msgs/Header header
# u_1 = u - m g: total rotor thrust minus weight [N]
float64 thrust
# u_2 = tau_psi: yawing input, psi'' = tau_psi in eq. 2 [rad/s^2]
float64 tau_yaw
# u_3 = tau_theta: pitching input, theta'' = tau_theta in eq. 2 [rad/s^2]
float64 tau_pitch
# u_4 = tau_phi: rolling input, phi'' = tau_phi in eq. 2 [rad/s^2]
float64 tau_roll

"""The built-in default study: the study every verb uses without a file, every number with its
source (an iris-class quadcopter carrying the thesis's .32 pistol, pitch plane, motor lag)."""

DEFAULT_STUDY = """\
# Built-in default study: an iris-class quadcopter carrying the thesis's .32 pistol 5 cm below
# its centre of mass, in the pitch plane, with first-order motor lag.
[plant]
model = "planar3dof"

[plant.params]
m = 2.18          # kg: PX4 SITL iris airframe 1.5 kg + 0.68 kg pistol (thesis Fig. 2.7)
I = 0.0331        # kg m^2: iris Iyy 0.029125 + pistol 0.05 m below the combined COM,
                  # airframe COM shift 0.0227 m, pistol's own 0.68*0.163^2/12
L1 = 0.13         # m: iris rotor x-offset (rear pair)
L2 = 0.13         # m: iris rotor x-offset (front pair)
g = 9.81          # m/s^2: thesis value
tau_motor = 0.02  # s: between the iris motor time constants 12.5 ms (up) and 25 ms (down)
f_max = 14.14     # N: two iris rotors, 2 x 5.84e-6 N/(rad/s)^2 x (1100 rad/s)^2

[launcher]
preset = "thesis-32acp"  # ~1.3 N s over the thesis's 0.593 ms barrel time
offset = 0.05            # m: barrel axis below the centre of mass (the thesis's Q)

[controller]
kind = "pid"
rate_hz = 250.0
# PD on theta (inner loop ~8 rad/s), PD on x (~1.5 rad/s) and on y (~3 rad/s), all zeta ~0.8
[controller.gains]
kp_theta = 2.1
kd_theta = 0.42
kp_x = 0.48
kd_x = 0.51
kp_y = 19.6
kd_y = 10.5

[scenario]
t_end = 3.0
output_dt = 0.001
shots = [0.5]
"""

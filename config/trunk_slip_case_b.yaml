# Trunk-SLIP (thesis ch. 4), SI units, Table 4.1 physical parameters; feedback case (b) of Table 4.2 / eq 4.17.
# Angles in degrees in this file, radians in code.
model: trunk-slip
physical:
  gravity: 9.81                 # g, m/s^2 (Table 4.1; 9.8 matches some printed digits better)
  mass: 80.0                    # m, kg
  inertia: 4.58                 # I, kg m^2
  leg_length: 1.0               # l0, m
  hip_to_com: 0.1               # r0, m
  stiffness: 20000.0            # k, N/m
  damping: 50.0                 # c, N s/m
control:
  feedback_case: b             # exproprioceptive stance (4.15), proprioceptive flight reset
  kp: 300.0
  kd: 5.0
  trunk_reference_deg: 5.0      # alpha_r
  leg_reference_deg: 143.0      # theta_r (printed, rounded; 144.18 reproduces case d's orbit)
guess:                          # the (unstable) fixed point at the printed theta_r
  speed_mps: 5.30371
  velocity_angle_deg: 12.7414
  trunk_angle_deg: 12.7732
  trunk_rate_deg_s: -7.5743
integrator:
  step: 2.0e-4                  # RK4 step, s
  control_mode: continuous      # continuous | sampled
  control_period: 1.0e-3        # s (sampled mode)

# actuated-SLIP (thesis ch. 2-3), dimensionless: m = g = l0 = 1.
# The Fig 3.1 point. Angles in degrees in this file, radians in code.
model: actuated-slip
physical:
  relative_stiffness: 11.224    # k_rel = k l0 / (m g)
  landing_angle_deg: 65.0       # beta, leg angle from the ground at touchdown
  hip_torque: 0.2236            # tau~ = tau / (m g l0), constant during stance
  damping_ratio: 0.5923         # zeta = c / (2 sqrt(k m))
guess:                          # fixed-point guess at touchdown (Fig 3.1 caption)
  speed: 0.9706                 # v~ (dimensionless)
  velocity_angle_rad: 0.1607    # delta, positive downward
integrator:
  step: 1.0e-3                  # RK4 step, dimensionless time
  control_mode: continuous      # continuous | sampled
  control_period: 1.0e-3

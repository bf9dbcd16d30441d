# tuned by slip-tune (max-eig: 0.9337 -> 0.6141, 37 evaluations) from config/biped_speed_regulator.yaml
# Extended Trunk-SLIP biped (thesis ch. 5), SI units. k = 22 kN/m; all three layers: speed feedback, transition regulator, speed regulator (v_cmd = 3.70 m/s, k_i tuned, see the first line; docs/conventions.md).
# Angles in degrees in this file, radians in code.
model: biped
physical:                       # Table 5.1 except the stiffness (docs/conventions.md: the published bounce needs k ~ 21-23 kN/m)
  gravity: 9.81                 # g, m/s^2
  body_mass: 55.0               # m_b, trunk mass, kg
  leg_mass: 10.0                # m_l, thigh mass, kg
  body_inertia: 5.0             # I_b, kg m^2
  leg_inertia: 1.0              # I_l, kg m^2
  leg_length: 0.9               # l0, leg rest length, m
  hip_to_body_com: 0.2          # r0, hip to trunk CoM, m
  hip_to_leg_com: 0.25          # r_l, hip to thigh CoM, m
  stiffness: 22000.0            # k, shank spring, N/m
  damping: 100.0                # c, shank damping, N s/m
control:
  # real-time layer (5.25-5.30), Table 5.2(a) gains
  trunk_kp: -400.0              # k_p^alpha, N m/rad
  trunk_kd: -100.0              # k_d^alpha, N m s/rad
  trunk_reference_deg: -17.1       # alpha_r (updated at touchdown when the transition regulator is on)
  leg_kp: 280.0                 # k_p^phi, N m/rad
  leg_kd: 30.0                  # k_d^phi, N m s/rad
  landing_angle_deg: 110.8         # phi_des (updated at liftoff when the transition regulator is on)
  stance_speed_gain: 0.0        # k_p^vs, N m s/m (sign opposite to the text, docs/conventions.md)
  flight_speed_gain: 3.0          # k_p^vf, N m s/m (literal printed sign of 5.29)
  desired_speed: 3.45             # v_des, m/s
  # event-to-event layer: transition regulator (5.31 at touchdown, 5.32 at liftoff)
  transition_regulator: true
  trunk_regulator_gain_deg: 1.1459  # k_alpha, deg s/m (= 0.02 rad s/m)
  trunk_base_deg: -16.77        # alpha_b
  leg_regulator_gain_deg: 1.0   # k_phi, deg s/m
  leg_base_deg: 115.03          # phi_b
  # stride-to-stride layer: speed regulator (5.33-5.34)
  speed_regulator: true
  commanded_speed: 3.70           # v_cmd, m/s
  speed_integral_gain: 0.4251167163     # k_i (tuned)
  speed_reset_window: 0.5       # integrator reset when |v_cmd - v_avg| > this, m/s
guess:                          # fixed point just after the left-touchdown impact
  speed_mps: 3.750379554
  velocity_angle_deg: 14.48107002
  left_leg_angle_deg: 111.1494624
  right_leg_angle_deg: 102.0296572
  right_leg_rate_deg_s: 151.1424397
  trunk_angle_deg: 9.897141388
  trunk_rate_deg_s: 30.75505286
  landing_angle_deg: 110.9350171   # controller memory: phi_des set at the last liftoff
  speed_integral_mps: -1.417472656  # controller memory: sum of (v_cmd - v_avg) over past strides
integrator:
  step: 1.0e-3                  # RK4 step, s (one step per 1 kHz control tick; fixed point as with 5e-4 to 1e-7, max|eig| to 1e-5)
  control_mode: continuous      # continuous | sampled
  control_period: 1.0e-3        # s (sampled mode)

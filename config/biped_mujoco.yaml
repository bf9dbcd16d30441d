# config/biped_hardware.yaml for the biped in MuJoCo's one-sided frictional contact (slip-bringup --plant mujoco; docs/sim2sim.md): the smallest change found that runs the unchanged layers 100 strides there through the estimator, a 0.02 kg foot and the estimator's touchdown slip window. On the project's plant it runs as biped_hardware.yaml.
# Angles in degrees in this file, radians in code.
model: biped
interface: hardware             # truth (default) | hardware: sensors in, efforts out, truth under /slip/truth/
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
  speed_integral_gain: 0.15     # k_i
  speed_reset_window: 0.5       # integrator reset when |v_cmd - v_avg| > this, m/s
guess:                          # fixed point just after the left-touchdown impact
  speed_mps: 3.750380
  velocity_angle_deg: 14.48107
  left_leg_angle_deg: 111.14946
  right_leg_angle_deg: 102.02966
  right_leg_rate_deg_s: 151.14244
  trunk_angle_deg: 9.89714
  trunk_rate_deg_s: 30.75505
  landing_angle_deg: 110.93502   # controller memory: phi_des set at the last liftoff
  speed_integral_mps: -4.017275  # controller memory: sum of (v_cmd - v_avg) over past strides
integrator:
  step: 1.0e-3                  # RK4 step, s (one step per 1 kHz control tick; fixed point as with 5e-4 to 1e-7, max|eig| to 1e-5)
  control_mode: continuous      # continuous | sampled
  control_period: 1.0e-3        # s (sampled mode)
sensors:                        # what the robot measures (docs/sensing.md); all zero = the truth
  encoder_counts: 16384         # hip encoders, counts/rev (14 bit)
  encoder_noise_deg: 0.0        # hip angle white noise, deg
  encoder_rate_noise_deg_s: 0.5 # hip rate white noise, deg/s
  imu_pitch_noise_deg: 0.1      # IMU attitude (AHRS) pitch noise, deg
  imu_pitch_bias_deg: 0.2       # and bias, deg
  gyro_noise_deg_s: 0.3         # gyro white noise per 1 kHz sample, deg/s (~0.014 deg/s/sqrt(Hz))
  gyro_bias_deg_s: 0.1          # gyro bias at start, deg/s
  gyro_bias_walk_deg_s_sqrt_s: 0.01  # gyro bias random walk, deg/s/sqrt(s)
  accel_noise: 0.05             # accelerometer white noise, m/s^2
  force_noise: 5.0              # foot force white noise, N
  leg_length_noise: 0.0005      # leg length white noise, m
  leg_rate_noise: 0.01          # leg length rate white noise, m/s
  latency_ticks: 1              # every reading one control tick (1 ms) late
  seed: 1                       # noise seed
estimator:
  pitch_filter_tau: 0.05        # complementary filter of the IMU attitude and gyro, s
  contact_on: 50.0              # a foot is on the ground above this force, N
  contact_off: 20.0             # and off it below this one, N
  touchdown_slip_window: 0.02   # after a touchdown the speed from the momentum, not the skidding foot's odometry, s
mujoco:                         # the biped in MuJoCo (docs/sim2sim.md); the rest at its defaults
  contact: physical             # one-sided, frictional
  foot_mass: 0.02               # kg: a tenth of the default (a light foot skids and bounces less at the touchdowns)

# ROS 2 parameter file for every node of the layered biped (run from the repository root):
#   slip-sim          --ros-args --params-file config/ros/biped_layers.params.yaml
#   slip-real-time    --ros-args --params-file config/ros/biped_layers.params.yaml
#   slip-event-layer  --ros-args --params-file config/ros/biped_layers.params.yaml
#   slip-stride-layer --ros-args --params-file config/ros/biped_layers.params.yaml
# then activate the layers: slip-switch --activate slip_real_time slip_event_layer slip_stride_layer
# and start the simulator (it starts paused): call /slip/pause with data: false (slip-bringup does all this).
# Gains left out here default to the control section of `config` (angles in degrees, as in the model files).
slip_simulator:
  ros__parameters:
    config: config/biped_speed_regulator.yaml
    control_period: 0.001        # s
    mode: lockstep               # lockstep | real_time
    watchdog_timeout: 0.05       # wall s
    safe_hip_damping: 5.0        # N m s/rad
    marker_period: 0.02          # sim s, 0 = no markers
    start_paused: true
slip_real_time:
  ros__parameters:
    config: config/biped_speed_regulator.yaml
    trunk_kp: -400.0             # k_p^alpha, N m/rad
    trunk_kd: -100.0             # k_d^alpha, N m s/rad
    leg_kp: 280.0                # k_p^phi, N m/rad
    leg_kd: 30.0                 # k_d^phi, N m s/rad
    stance_speed_gain: 0.0       # k_p^vs, N m s/m
    flight_speed_gain: 3.0       # k_p^vf, N m s/m
slip_event_layer:
  ros__parameters:
    config: config/biped_speed_regulator.yaml
    trunk_regulator_gain_deg: 1.1459   # k_alpha, deg s/m
    trunk_base_deg: -16.77             # alpha_b
    leg_regulator_gain_deg: 1.0        # k_phi, deg s/m
    leg_base_deg: 115.03               # phi_b
slip_stride_layer:
  ros__parameters:
    config: config/biped_speed_regulator.yaml
    commanded_speed: 3.70        # v_cmd, m/s
    speed_integral_gain: 0.15    # k_i
    speed_reset_window: 0.5      # m/s

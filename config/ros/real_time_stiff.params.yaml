# A second real-time layer node for swap experiments: the published gains (Table 5.2(a), as in
# config/biped_speed_regulator.yaml) with the swing-leg PD 30 % stiffer, and a 20-tick bumpless ramp
# at activation (slip_control/laws/bumpless.py). Start it beside the default nodes:
#   slip-bringup --layer real_time:slip_real_time_stiff:config/ros/real_time_stiff.params.yaml \
#                --switch-at 10:slip_real_time_stiff,slip_real_time
# or by hand beside a running system, then swap with slip-switch (docs/runtime.md, "Switching layers"):
#   slip-real-time --ros-args -r __node:=slip_real_time_stiff -p config:=config/biped_speed_regulator.yaml \
#                  --params-file config/ros/real_time_stiff.params.yaml
# (A 30 % stiffer trunk gain, trunk_kp = -520, makes this gait fall within 4 strides, switched or not.)
# Gains left out default to the control section of `config`.
slip_real_time_stiff:
  ros__parameters:
    leg_kp: 364.0                # k_p^phi, N m/rad (1.3 x 280)
    leg_kd: 39.0                 # k_d^phi, N m s/rad (1.3 x 30)
    activation_ramp_ticks: 20    # blend from the applied torque over 20 ticks (20 ms at 1 kHz); 0 = at once

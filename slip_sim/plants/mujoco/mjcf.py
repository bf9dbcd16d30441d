"""The biped's MJCF, generated from its parameters (never a hand-kept copy).

Planar: the hip is the root body's origin, on a slide along x, a slide along z and a hinge about +y
(the trunk pitch ``alpha``: MuJoCo's positive rotation about +y tilts the trunk's +z axis towards +x,
the model's leaning forward). The trunk's mass ``m_b`` and inertia ``I_b`` sit ``r0`` up its axis. Each
thigh hangs from a hip hinge about +y whose angle is the hip encoder's ``q = pi/2 - phi - alpha`` (0: the
thigh along the trunk axis, downwards), with ``m_l``, ``I_l`` at ``r_l`` down the thigh and a motor whose
torque is the model's ``u`` (the trunk's on the thigh about +y). The shank is a slide joint along the
thigh, its coordinate ``s`` the spring's compression (the leg length is ``l0 - s``), with the
configuration's stiffness and damping at rest at ``s = 0`` and a stop there (``s >= 0``: a spring
shank does not extend beyond its rest length). Its foot is a small mass with a sphere whose centre is
the model's point foot; the ground plane lies ``foot_radius`` below z = 0, so a foot on the ground has
its centre at z = 0, the model's ground height.

Sensors are MuJoCo's own: the hips' and shanks' joint positions and velocities, the hip motors' forces,
the IMU site's orientation, gyro and accelerometer (on the trunk at the hip, as the project's sensor
model has it) and a force sensor at each foot (the force the shank transmits to the foot, in the foot's
frame: ``-z`` is the leg's compression force). In ``model`` contact each foot has a pin (a ``connect``
equality to the world, off until the plant turns it on at touchdown) and no contact geometry."""

from __future__ import annotations

from slip_sim.models.biped import BipedParameters
from slip_sim.plants.mujoco.params import MujocoParameters

SIDES = ("left", "right")
#: the sensor names, in the order of ``data.sensordata``'s blocks (each of the given width)
SENSORS = (
    *(f"{side}_hip_pos" for side in SIDES), *(f"{side}_hip_vel" for side in SIDES),
    *(f"{side}_shank_pos" for side in SIDES), *(f"{side}_shank_vel" for side in SIDES),
    *(f"{side}_hip_effort" for side in SIDES),
    "imu_quat", "imu_gyro", "imu_accel", *(f"{side}_foot_force" for side in SIDES),
)


def _f(value: float) -> str:
    return repr(float(value))


def _leg(side: str, body: BipedParameters, mj: MujocoParameters, pinned: bool) -> str:
    l0, r = body.leg_length, mj.foot_radius
    contact = 'contype="0" conaffinity="0"' if pinned else 'contype="1" conaffinity="1" condim="3"'
    inertia = _f(body.leg_inertia)
    foot_inertia = _f(0.4 * mj.foot_mass * r * r)
    return f"""
      <body name="{side}_thigh">
        <joint name="{side}_hip" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 {_f(-body.hip_to_leg_com)}" mass="{_f(body.leg_mass)}"
                  diaginertia="{inertia} {inertia} {inertia}"/>
        <geom type="capsule" fromto="0 0 0 0 0 {_f(-0.5 * l0)}" size="0.03" contype="0" conaffinity="0"
              mass="0" group="1"/>
        <body name="{side}_foot" pos="0 0 {_f(-l0)}">
          <joint name="{side}_shank" type="slide" axis="0 0 1" limited="true" range="0 {_f(0.5 * l0)}"
                 stiffness="{_f(body.stiffness)}" springref="0" damping="{_f(body.damping)}"/>
          <inertial pos="0 0 0" mass="{_f(mj.foot_mass)}"
                    diaginertia="{foot_inertia} {foot_inertia} {foot_inertia}"/>
          <geom name="{side}_foot" type="sphere" size="{_f(r)}" {contact} mass="0"/>
          <geom type="capsule" fromto="0 0 0 0 0 {_f(0.5 * l0)}" size="0.015" contype="0" conaffinity="0"
                mass="0" group="1"/>
          <site name="{side}_foot" pos="0 0 0"/>
        </body>
      </body>"""


def biped_mjcf(body: BipedParameters, mj: MujocoParameters) -> str:
    """The MJCF text of the biped with ``body``'s parameters and ``mj``'s engine settings, the hip at
    the world origin in the reference pose (every joint at 0: the root slides are the hip's x and z)."""
    pinned = mj.contact == "model"
    solref = f"{_f(mj.contact_time_constant)} {_f(mj.contact_damping_ratio)}"
    legs = "".join(_leg(side, body, mj, pinned) for side in SIDES)
    limit = _f(mj.hip_torque_limit)
    motors = "".join(
        f'\n    <motor name="{side}_hip" joint="{side}_hip" gear="1" ctrllimited="true" '
        f'ctrlrange="-{limit} {limit}"/>' for side in SIDES)
    pins = "".join(
        f'\n    <connect name="{side}_pin" body1="{side}_foot" body2="world" anchor="0 0 0" active="false" '
        f'solref="{solref}"/>' for side in SIDES) if pinned else ""
    sensors = "".join(
        [f'\n    <jointpos name="{side}_hip_pos" joint="{side}_hip"/>' for side in SIDES]
        + [f'\n    <jointvel name="{side}_hip_vel" joint="{side}_hip"/>' for side in SIDES]
        + [f'\n    <jointpos name="{side}_shank_pos" joint="{side}_shank"/>' for side in SIDES]
        + [f'\n    <jointvel name="{side}_shank_vel" joint="{side}_shank"/>' for side in SIDES]
        + [f'\n    <actuatorfrc name="{side}_hip_effort" actuator="{side}_hip"/>' for side in SIDES]
        + ['\n    <framequat name="imu_quat" objtype="site" objname="imu"/>',
           '\n    <gyro name="imu_gyro" site="imu"/>', '\n    <accelerometer name="imu_accel" site="imu"/>']
        + [f'\n    <force name="{side}_foot_force" site="{side}_foot"/>' for side in SIDES])
    trunk_inertia = _f(body.body_inertia)
    return f"""<mujoco model="slip_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(mj.substep)}" integrator="implicitfast" gravity="0 0 {_f(-body.gravity)}"/>
  <default>
    <geom friction="{_f(mj.friction)} 0 0" solref="{solref}" solimp="0.95 0.99 0.001"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {_f(-mj.foot_radius)}"/>
    <body name="trunk" pos="0 0 0">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 {_f(body.hip_to_body_com)}" mass="{_f(body.body_mass)}"
                diaginertia="{trunk_inertia} {trunk_inertia} {trunk_inertia}"/>
      <geom type="capsule" fromto="0 0 0 0 0 {_f(2.0 * body.hip_to_body_com)}" size="0.06" contype="0"
            conaffinity="0" mass="0" group="1"/>
      <site name="imu" pos="0 0 0"/>{legs}
    </body>
  </worldbody>
  <actuator>{motors}
  </actuator>
  <equality>{pins}
  </equality>
  <sensor>{sensors}
  </sensor>
</mujoco>
"""

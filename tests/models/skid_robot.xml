<!--
  A ROS-style differential drive used by the doctor's defect scenes (skid_*.xml), which include it
  after defining its default classes "tyre" (the wheels' collision geom) and "caster".
    * base_link's origin is on the ground (a base_footprint), the axle 0.08 m above it;
    * the free joint is named floating_base;
    * the hinges are mirrored as URDF exporters write them: the right one along -y, the left along
      +y, so positive rotation drives the right wheel backward (sign -1) and the left forward (+1);
    * <general> actuators (fixed gain 2, no bias, no dynamics: torque motors) on the joints,
      ctrlrange +-2.5 (5 N m) and forcerange +-4 N m, which is the tighter limit.
  r = 0.08 m, b = 0.2 m, m = 6 + 2 x 0.4 = 6.8 kg, wheel spin inertia 0.5 x 0.4 x 0.08^2 = 1.28e-3 kg m^2,
  J = 0.08 + 2 (6.6e-4 + 0.4 x 0.2^2) = 0.11332 kg m^2 (centre of mass over the axle midpoint).
-->
<mujoco model="skid_robot">
  <worldbody>
    <body name="base_link" pos="0 0 0">
      <freejoint name="floating_base"/>
      <inertial pos="0 0 0.1" mass="6" diaginertia="0.04 0.06 0.08"/>
      <geom name="chassis" type="box" size="0.18 0.14 0.05" pos="0 0 0.13" contype="0" conaffinity="0"
            rgba="0.9 0.6 0.1 1"/>
      <geom name="caster_front" class="caster" pos="0.15 0 0.02"/>
      <geom name="caster_rear" class="caster" pos="-0.15 0 0.02"/>
      <body name="right_wheel_link" pos="0 -0.2 0.08">
        <inertial pos="0 0 0" mass="0.4" diaginertia="6.6e-4 1.28e-3 6.6e-4"/>
        <joint name="right_wheel_joint" type="hinge" axis="0 -1 0" damping="0.03"/>
        <geom name="right_tyre" class="tyre"/>
        <geom name="right_rim" type="cylinder" size="0.08 0.025" euler="90 0 0" contype="0" conaffinity="0"
              rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="left_wheel_link" pos="0 0.2 0.08">
        <inertial pos="0 0 0" mass="0.4" diaginertia="6.6e-4 1.28e-3 6.6e-4"/>
        <joint name="left_wheel_joint" type="hinge" axis="0 1 0" damping="0.03"/>
        <geom name="left_tyre" class="tyre"/>
        <geom name="left_rim" type="cylinder" size="0.08 0.025" euler="90 0 0" contype="0" conaffinity="0"
              rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="right_drive" joint="right_wheel_joint" gainprm="2" ctrllimited="true" ctrlrange="-2.5 2.5"
             forcelimited="true" forcerange="-4 4"/>
    <general name="left_drive" joint="left_wheel_joint" gainprm="2" ctrllimited="true" ctrlrange="-2.5 2.5"
             forcelimited="true" forcerange="-4 4"/>
  </actuator>
</mujoco>

<!--
  A light, strongly damped differential drive (a 0.7 kg toy robot on small geared motors whose
  back-EMF dominates), used by the doctor's tests through damped_light_ddr.xml (one contact point
  per wheel) and damped_light_cylinder.xml (flat cylinders, two rim contacts per wheel). Those
  scenes define the default class "tyre" (the wheels' collision geom) and include this file.
    * r = 0.03 m, b = 0.06 m; chassis 0.6 kg + 2 wheels x 0.05 kg = 0.7 kg, centre of mass over the
      axle midpoint; wheel spin inertia 0.5 x 0.05 x 0.03^2 = 2.25e-5 kg m^2.
    * J = 1.0e-3 (chassis) + 2 (1.2e-5 + 0.05 x 0.06^2) = 1.384e-3 kg m^2 about the axle midpoint.
    * M_w (Eq. 14.31): straight m r^2 / 2 + Iw = 3.375e-4, turning J r^2 / (2 b^2) + Iw = 1.955e-4 kg m^2.
    * c = 0.0375 N m s/rad on each wheel joint: damping time constants M_w / c = 9.0 ms (straight),
      5.2 ms (turning), where nhsim's 9 kg DDR has 2.3 s and 1.6 s.
    * Torque motors, gear 1, +-0.6 N m: top speed 0.6 / c = 16 rad/s (0.48 m/s).
-->
<mujoco model="damped_light_robot">
  <worldbody>
    <body name="chassis" pos="0 0 0.03">
      <freejoint name="root"/>
      <inertial pos="0 0 0.01" mass="0.6" diaginertia="5e-4 7e-4 1.0e-3"/>
      <geom name="deck" type="box" size="0.06 0.045 0.012" pos="0 0 0.01" contype="0" conaffinity="0"
            rgba="0.2 0.5 0.8 1"/>
      <!-- frictionless ball casters with priority over the floor, touching at rest -->
      <geom name="front_caster" type="sphere" size="0.006" pos="0.05 0 -0.024" condim="1" priority="2"/>
      <geom name="rear_caster" type="sphere" size="0.006" pos="-0.05 0 -0.024" condim="1" priority="2"/>
      <body name="right_wheel" pos="0 -0.06 0">
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.2e-5 2.25e-5 1.2e-5"/>
        <joint name="right_wheel" type="hinge" axis="0 1 0" damping="0.0375"/>
        <geom name="right_tyre" class="tyre" mass="0"/>
        <geom name="right_rim" type="cylinder" size="0.03 0.008" euler="90 0 0" contype="0" conaffinity="0"
              mass="0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="left_wheel" pos="0 0.06 0">
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.2e-5 2.25e-5 1.2e-5"/>
        <joint name="left_wheel" type="hinge" axis="0 1 0" damping="0.0375"/>
        <geom name="left_tyre" class="tyre" mass="0"/>
        <geom name="left_rim" type="cylinder" size="0.03 0.008" euler="90 0 0" contype="0" conaffinity="0"
              mass="0" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="right_motor" joint="right_wheel" gear="1" ctrllimited="true" ctrlrange="-0.6 0.6"/>
    <motor name="left_motor" joint="left_wheel" gear="1" ctrllimited="true" ctrlrange="-0.6 0.6"/>
  </actuator>
</mujoco>

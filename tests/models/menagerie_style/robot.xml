<!--
  A differential drive written the way MuJoCo Menagerie writes robots: the robot in its own file,
  included by scene.xml; every constant in a <default> class named by role; hinges mirrored (each
  wheel's axis points outward, so the right wheel's sign is -1 and the left's +1); torque motors
  limited through ctrlrange in their class.

  Values to check a reader against (SI units):
    r   = 0.06 m          wheel collision ellipsoid semi-axes (0.06, 0.06, 0.01), thin across the axle
    b   = 0.14 m          wheel centres at y = -0.14 (right) and +0.14 (left)
    m   = 3.4 kg          chassis 3.0 + 2 wheels x 0.2
    c   = 0.02 N m s/rad  each wheel joint's damping (class wheel)
    torque limit 1.5 N m  ctrlrange +-1.5, gear 1 (class drive)
-->
<mujoco model="menagerie_style_ddr">
  <default>
    <default class="menagerie_ddr">
      <default class="wheel">
        <joint type="hinge" damping="0.02" armature="1e-4"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.06 0.015" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.15 1"/>
        </default>
        <default class="wheel_collision">
          <geom type="ellipsoid" size="0.06 0.06 0.01" condim="3" group="3" mass="0.2"/>
        </default>
      </default>
      <default class="caster">
        <geom type="sphere" size="0.02" condim="1" priority="2" mass="0" group="3"/>
      </default>
      <default class="drive">
        <motor ctrlrange="-1.5 1.5" ctrllimited="true" gear="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0.06" childclass="menagerie_ddr">
      <freejoint name="root"/>
      <inertial pos="0 0 0.03" mass="3.0" diaginertia="0.02 0.03 0.04"/>
      <geom name="chassis" type="box" size="0.15 0.11 0.03" pos="0 0 0.04" contype="0" conaffinity="0" rgba="0.8 0.5 0.1 1"/>
      <geom name="front_caster" class="caster" pos="0.12 0 -0.04"/>
      <geom name="rear_caster" class="caster" pos="-0.12 0 -0.04"/>
      <body name="right_wheel_link" pos="0 -0.14 0" zaxis="0 -1 0">
        <joint name="right_wheel_joint" class="wheel" axis="0 0 1"/>
        <geom class="wheel_visual"/>
        <geom name="right_wheel_contact" class="wheel_collision"/>
      </body>
      <body name="left_wheel_link" pos="0 0.14 0" zaxis="0 1 0">
        <joint name="left_wheel_joint" class="wheel" axis="0 0 1"/>
        <geom class="wheel_visual"/>
        <geom name="left_wheel_contact" class="wheel_collision"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="right_motor" class="drive" joint="right_wheel_joint"/>
    <motor name="left_motor" class="drive" joint="left_wheel_joint"/>
  </actuator>
</mujoco>

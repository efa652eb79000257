<!--
  A small tendon-driven differential drive, written in a style unlike nhsim's models/ddr:
    * the free joint is unnamed;
    * the base body "hull" is turned 90 degrees in the world (its +x, forward, points along world +y)
      and its origin is the hull's centre, 40 mm ahead of the axle;
    * each wheel body is a frame turned so that its local z is the axle, and both hinges are
      axis="0 0 1" in those frames, pointing to the robot's RIGHT (base -y, world +x): positive
      rotation of either joint drives the robot backward, so both axis signs are -1;
    * the wheels are driven through two fixed tendons, a sum and a difference, by two motors;
    * a cylinder is the visual wheel, an ellipsoid thin across the axle the collision wheel
      (one contact point), and two frictionless ball casters outrank the floor;
    * the centre of mass is over the axle midpoint (as Eq. 14.31 assumes: no m d omega^2 term).

  Values to check a reader against (SI units):
    r   = 0.05 m                  ellipsoid semi-axes (0.05, 0.05, 0.008), equal ones across the axle
    b   = 0.11 m                  wheel centres at base y = -0.11 (right) and +0.11 (left)
    m   = 2.4 kg                  hull 2.0 + 2 wheels x 0.2
    J   = 0.0301 kg m^2           hull 0.025 about its centre of mass over the axle midpoint,
                                   wheels 2 (1.3e-4 + 0.2 0.11^2)
    Iw  = 2.5e-4 + 5e-5 kg m^2    wheel spin inertia 0.5 m r^2 plus joint armature 5e-5
    c   = 0.01 N m s/rad          each wheel joint's damping
    W   = [[1, 0.5], [1, -0.5]]   torque on (right, left) joints per unit ctrl of (drive, steer):
                                   drive = tendon right + left (gear 1), steer = right - left (gear 0.5)
    torque limit 0.8 N m          ctrlrange +-2 would allow 1 N m on every wheel combination;
                                   the joints' actuatorfrcrange +-0.8 is tighter
-->
<mujoco model="tendon_ddr">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="4 4 0.1" friction="0.9 0 0" condim="3" priority="1" solref="0.004 1"
          rgba="0.7 0.7 0.7 1"/>

    <body name="hull" pos="0.5 -0.3 0.05" quat="0.7071067811865476 0 0 0.7071067811865476">
      <freejoint/>
      <inertial pos="-0.04 0 0.02" mass="2.0" diaginertia="0.01 0.02 0.025"/>
      <geom name="shell" type="box" size="0.1 0.07 0.03" pos="0.02 0 0.03" contype="0" conaffinity="0"
            rgba="0.2 0.4 0.8 1"/>
      <!-- Ball casters 0.015 m front and rear, bottoms at floor height, frictionless with priority. -->
      <geom name="ball_front" type="sphere" size="0.015" pos="0.1 0 -0.035" condim="1" priority="2" mass="0"/>
      <geom name="ball_rear" type="sphere" size="0.015" pos="-0.18 0 -0.035" condim="1" priority="2" mass="0"/>

      <body name="wheel_r" pos="-0.04 -0.11 0" zaxis="0 -1 0">
        <inertial pos="0 0 0" mass="0.2" diaginertia="1.3e-4 1.3e-4 2.5e-4"/>
        <joint name="spin_r" type="hinge" axis="0 0 1" damping="0.01" armature="5e-5" actuatorfrcrange="-0.8 0.8"/>
        <geom name="tyre_r" type="cylinder" size="0.05 0.012" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
        <geom name="contact_r" type="ellipsoid" size="0.05 0.05 0.008" priority="0" group="3"/>
      </body>
      <body name="wheel_l" pos="-0.04 0.11 0" zaxis="0 -1 0">
        <inertial pos="0 0 0" mass="0.2" diaginertia="1.3e-4 1.3e-4 2.5e-4"/>
        <joint name="spin_l" type="hinge" axis="0 0 1" damping="0.01" armature="5e-5" actuatorfrcrange="-0.8 0.8"/>
        <geom name="tyre_l" type="cylinder" size="0.05 0.012" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
        <geom name="contact_l" type="ellipsoid" size="0.05 0.05 0.008" priority="0" group="3"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="sum">
      <joint joint="spin_r" coef="1"/>
      <joint joint="spin_l" coef="1"/>
    </fixed>
    <fixed name="difference">
      <joint joint="spin_r" coef="1"/>
      <joint joint="spin_l" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="drive" tendon="sum" gear="1" ctrlrange="-2 2"/>
    <motor name="steer" tendon="difference" gear="0.5" ctrlrange="-2 2"/>
  </actuator>
</mujoco>

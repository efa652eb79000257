<!--
  A differential drive written in the style of MuJoCo's sample models and of every model compiled
  from URDF: nothing is named but the two wheel hinges (which --wheels names). The floor geom, the
  bodies, the free joint, the geoms and the actuators carry no name; classes set their properties.
    * one file, no <include>; <default> classes for the wheels, the casters and the motors;
    * the chassis origin is the axle midpoint, +x forward, z up (as nhsim's own DDR), but the
      robot starts away from the world origin;
    * each wheel has a visual cylinder (no contacts) and a collision ellipsoid thin across the axle
      (one contact point); two frictionless ball casters outrank the floor;
    * the floor outranks the wheels (priority 1 over 0): the wheel-floor friction is the floor's; its
      contact is stiff (solref 0.004 = 2 dt), so the casters' default soft contact carries little load;
    * a "dc_motor" default class, for nhsim run --motor dc.

  Values to check a reader against (SI units):
    r   = 0.06 m                 ellipsoid semi-axes (0.06, 0.06, 0.008), the equal ones across the axle
    b   = 0.12 m                 wheel centres at chassis y = -0.12 (right) and +0.12 (left)
    m   = 3.0 kg                 chassis 2.6 + 2 wheels x 0.2
    J   = 0.04012 kg m^2         chassis 0.034, wheels 2 (1.8e-4 + 0.2 0.12^2)
    Iw  = 3.6e-4 kg m^2          wheel spin inertia 0.5 m r^2
    c   = 0.01 N m s/rad         each wheel joint's damping
    torque limit 1.5 N m         ctrlrange +-1.5, gear 1
-->
<mujoco model="unnamed_ddr">
  <compiler angle="degree"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="robot">
      <joint damping="0"/>
      <geom contype="1" conaffinity="1"/>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" damping="0.01"/>
        <default class="wheel_collision">
          <geom type="ellipsoid" size="0.06 0.06 0.008" euler="90 0 0" condim="3" priority="0" group="3"
                mass="0"/>
        </default>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.06 0.012" euler="90 0 0" contype="0" conaffinity="0" group="1"
                rgba="0.1 0.1 0.1 1" mass="0"/>
        </default>
      </default>
      <default class="caster">
        <geom type="sphere" size="0.015" condim="1" priority="2" rgba="0.6 0.6 0.6 1" mass="0"/>
      </default>
      <default class="motor">
        <motor gear="1" ctrllimited="true" ctrlrange="-1.5 1.5"/>
      </default>
      <default class="dc_motor">
        <!-- 12 V, stall torque 6 N m and no-load speed 25 rad/s at the wheel (1.5 m/s), current-mode driver. -->
        <dcmotor gear="1" nominal="12 6 25" input="ff" controller="0 0 0 0 0 12" ctrllimited="true"
                 ctrlrange="-1.5 1.5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom type="plane" size="5 5 0.1" friction="0.9 0.005 0.0001" condim="3" priority="1" solref="0.004 1"
          rgba="0.7 0.7 0.7 1"/>

    <body childclass="robot" pos="0.3 -0.2 0.06">
      <freejoint/>
      <inertial pos="0 0 0.02" mass="2.6" diaginertia="0.012 0.025 0.034"/>
      <geom type="box" size="0.12 0.09 0.03" pos="0 0 0.03" contype="0" conaffinity="0" rgba="0.2 0.5 0.3 1"/>
      <geom class="caster" pos="0.1 0 -0.045"/>
      <geom class="caster" pos="-0.1 0 -0.045"/>
      <body pos="0 -0.12 0">
        <inertial pos="0 0 0" mass="0.2" diaginertia="1.8e-4 3.6e-4 1.8e-4"/>
        <joint name="wheel_r" class="wheel"/>
        <geom class="wheel_collision"/>
        <geom class="wheel_visual"/>
      </body>
      <body pos="0 0.12 0">
        <inertial pos="0 0 0" mass="0.2" diaginertia="1.8e-4 3.6e-4 1.8e-4"/>
        <joint name="wheel_l" class="wheel"/>
        <geom class="wheel_collision"/>
        <geom class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor class="motor" joint="wheel_r"/>
    <motor class="motor" joint="wheel_l"/>
  </actuator>
</mujoco>

<!--
  velocity_ddr.xml made drivable (ROS diff_drive_controller style: the wheels are velocity servos,
  <velocity kv="0.2">, whose ctrl is a wheel speed). velocity_ddr.xml itself is kept as the doctor's
  defect model; two of the doctor's findings on it are fixed here:
    * a rear caster (frictionless, condim 1) beside the front skid: with only the front skid the
      robot tips back 16.8 degrees onto its chassis;
    * integrator="implicitfast": kv 2 on a wheel of 1.44e-4 kg m^2 is unstable under Euler at 5 ms
      (69 times the error per step); implicitfast integrates the servos' velocity gain implicitly;
    * kv 0.2, not 2: the servo's time constant on the rolling robot, M_w / kv (3.2e-3 kg m^2 straight
      ahead), is then 16 ms, three steps; at kv 2 it is 1.6 ms, under one 5 ms step, and implicitfast,
      stable, integrates it wrongly: the robot rolls 42 % farther than r times its wheels' angle at
      low speed (0.5 rad/s), 14 % at 1 ms, where Euler at 0.5 ms rolls as the wheels turn.
  And a force range, forcelimited: nhsim runs the wheels in torque mode by default, with torque
  motors at the servos' force range (+-0.3 N m); the run option actuation native (nhsim.run(..., actuation="native"))
  runs the servos themselves.
-->
<mujoco model="velocity_servo_ddr">
  <option timestep="0.005" integrator="implicitfast"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1"/>
    <body name="robot" pos="0 0 0.06">
      <freejoint name="base_free"/>
      <geom name="body" type="box" size="0.1 0.08 0.03" pos="0 0 0.03" mass="1.5"/>
      <geom name="skid" type="sphere" size="0.01" pos="0.08 0 -0.05" condim="1" priority="1" mass="0"/>
      <geom name="caster" type="sphere" size="0.01" pos="-0.08 0 -0.05" condim="1" priority="1" mass="0"/>
      <body name="wr" pos="0 -0.1 0">
        <joint name="wheel_right" axis="0 1 0"/>
        <geom name="wr_geom" type="sphere" size="0.06" mass="0.1"/>
      </body>
      <body name="wl" pos="0 0.1 0">
        <joint name="wheel_left" axis="0 1 0"/>
        <geom name="wl_geom" type="sphere" size="0.06" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vel_right" joint="wheel_right" kv="0.2" ctrlrange="-10 10" forcelimited="true" forcerange="-0.3 0.3"/>
    <velocity name="vel_left" joint="wheel_left" kv="0.2" ctrlrange="-10 10" forcelimited="true" forcerange="-0.3 0.3"/>
  </actuator>
</mujoco>

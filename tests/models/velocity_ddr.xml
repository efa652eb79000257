<!--
  A differential drive whose wheels are velocity servos (<velocity kv=...>): the ctrl is a wheel
  speed, and MuJoCo's actuator closes the loop. nhsim's torque-level controllers need torque motors,
  so nhsim.mjcf_ddr.derive refuses it, naming both actuators.
-->
<mujoco model="velocity_ddr">
  <option timestep="0.005"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1"/>
    <body name="robot" pos="0 0 0.06">
      <freejoint name="base_free"/>
      <geom name="body" type="box" size="0.1 0.08 0.03" pos="0 0 0.03" mass="1.5"/>
      <geom name="skid" type="sphere" size="0.01" pos="0.08 0 -0.05" condim="1" priority="1" mass="0"/>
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
    <velocity name="vel_right" joint="wheel_right" kv="2" ctrlrange="-10 10"/>
    <velocity name="vel_left" joint="wheel_left" kv="2" ctrlrange="-10 10"/>
  </actuator>
</mujoco>

<!-- Menagerie's pattern: the scene owns floor, light and options, and includes the robot. -->
<mujoco model="menagerie_style_scene">
  <include file="robot.xml"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" friction="1 0 0" condim="3" priority="1" solref="0.004 1"/>
  </worldbody>
</mujoco>

<!-- Defect: a very soft contact, solref time constant 0.1 s (50 timesteps) on every geom: regularized friction lets the wheels creep sideways. -->
<mujoco model="skid_soft">
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <geom solref="0.1 1"/>
    <default class="tyre"><geom type="ellipsoid" size="0.08 0.08 0.01" euler="90 0 0" condim="3"/></default>
    <default class="caster"><geom type="sphere" size="0.02" condim="1" priority="2"/></default>
  </default>
  <include file="skid_robot.xml"/>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.1" friction="1 0 0" condim="3" priority="1"/>
  </worldbody>
</mujoco>

<!-- Defect: flat cylinder collision wheels, which touch the floor at their two rim edges and scrub when turning. -->
<mujoco model="skid_cylinder">
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <default class="tyre"><geom type="cylinder" size="0.08 0.025" euler="90 0 0" condim="3"/></default>
    <default class="caster"><geom type="sphere" size="0.02" condim="1" priority="2"/></default>
  </default>
  <include file="skid_robot.xml"/>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.1" friction="1 0 0" condim="3" priority="1" solref="0.004 1"/>
  </worldbody>
</mujoco>

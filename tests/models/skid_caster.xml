<!-- Defect: casters with condim 1 but no priority: MuJoCo mixes condim and friction with the floor's by max, so they get condim 3 and friction 1 and drag. -->
<mujoco model="skid_caster">
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <default class="tyre"><geom type="ellipsoid" size="0.08 0.08 0.01" euler="90 0 0" condim="3"/></default>
    <default class="caster"><geom type="sphere" size="0.02" condim="1"/></default>
  </default>
  <include file="skid_robot.xml"/>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.1" friction="1 0 0" condim="3" solref="0.004 1"/>
  </worldbody>
</mujoco>

<!-- Defect: condim 6 wheels with 4 mm rolling friction (5 % rolling resistance on r = 0.08 m) and 5 mm torsional friction; the floor has no priority, so the wheels' condim and friction win by max. -->
<mujoco model="skid_rolling">
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <default class="tyre"><geom type="ellipsoid" size="0.08 0.08 0.01" euler="90 0 0" condim="6" friction="1 0.005 0.004"/></default>
    <default class="caster"><geom type="sphere" size="0.02" condim="1" priority="2"/></default>
  </default>
  <include file="skid_robot.xml"/>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.1" friction="1 0 0" condim="3" solref="0.004 1"/>
  </worldbody>
</mujoco>

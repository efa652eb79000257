<!-- The light, strongly damped DDR (damped_light_robot.xml) on flat cylinder collision wheels, 16 mm
     wide, which touch the floor at their two rim edges and scrub when turning. Otherwise as
     damped_light_ddr.xml.
     nhsim doctor: wheel-multi-contact and eq-14-31-mismatch: straight within 0.2 %, but at the doctor's
     10.5 mN m steps the scrub holds the wheels nearly still when turning (95.5 % off Eq. 14.31 in place,
     the yaw rate 96 % less). -->
<mujoco model="damped_light_cylinder">
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <default class="tyre"><geom type="cylinder" size="0.03 0.008" euler="90 0 0" condim="3"/></default>
  </default>
  <include file="damped_light_robot.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" friction="1 0 0" condim="3" priority="1" solref="0.002 1"/>
  </worldbody>
</mujoco>

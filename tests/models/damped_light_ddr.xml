<!-- The light, strongly damped DDR (damped_light_robot.xml): one contact point per wheel, the collision
     geom an ellipsoid of radius r, 8 mm thin across the axle. A 1 ms step (the damping time constants
     are 9 and 5 steps), a 2 dt contact, frictionless casters with priority.
     nhsim doctor: clean; the wheel speeds follow Eq. 14.31 to 0.8 % over 45-90 ms after a torque step
     (10 time constants) and reach tau/c; nhsim's default wheel loop (kp_w 0.8) is too fast for it
     (kp_w dt / M_w 4.1: loop-too-fast). -->
<mujoco model="damped_light_ddr">
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <default class="tyre"><geom type="ellipsoid" size="0.03 0.03 0.004" euler="90 0 0" condim="3"/></default>
  </default>
  <include file="damped_light_robot.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" friction="1 0 0" condim="3" priority="1" solref="0.002 1"/>
  </worldbody>
</mujoco>

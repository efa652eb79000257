<!--
  Differential drive robot (DDR), Pioneer-3DX class.
  Spong, Hutchinson & Vidyasagar, Robot Modeling and Control (2nd ed.), Sec. 14.5, Eqs. 14.29-14.31.

  Frame: the chassis body origin is the axle midpoint, at wheel-centre height; x forward, z up.
  The chassis centre of mass lies on the vertical through the axle midpoint, so the planar
  dynamics are exactly Eq. 14.31 (no m*d*omega^2 coupling from an offset centre of mass).

  Parameters (SI units), and where they come from:
    r   = 0.0975 m          wheel radius: Pioneer 3-DX 195 mm drive wheels
    2b  = 0.330 m           track (b = 0.165 m): Pioneer 3-DX wheel spacing class
    m   = 9.0 kg            total mass = chassis 8.0 kg + 2 wheels x 0.5 kg (Pioneer 3-DX: 9 kg)
    Iw  = 2.377e-3 kg m^2   wheel spin inertia, uniform disk 0.5*0.5*r^2
    J   = 0.1750 kg m^2     yaw inertia about the axle midpoint (chassis 0.1455 + wheels 2*(0.5 b^2 + 0.00120))
    c   = 0.02 N m s/rad    viscous damping of each wheel joint (motor back-EMF + bearings): the c of Eq. 14.31
    tau = +-3.0 N m         torque limit at the wheel (geared 12 V DC motor class): 2*tau/(r m) = 6.8 m/s^2,
                            below the 8.0 m/s^2 that mu = 1 allows on the wheels' 91 % of the weight,
                            so torque alone spins the wheels out only below mu = 0.75.
  Contact design (see ../../README.md, "Contact"):
    * One contact point per wheel: the collision geom is an ellipsoid of radius r, 2 cm thin across the
      axle. A flat cylinder touches at its two rim edges, and turning in place then scrubs them
      against each other (about half of Eq. 14.31's yaw acceleration); one point rolls freely.
    * condim 3 on the wheel contact: sliding friction only. No torsional friction at a point contact,
      no rolling resistance (MuJoCo's default 0.005 m would be 5 % of r, five times a real tyre).
    * The casters are frictionless (condim 1) with priority 2 over the floor, so the floor's friction
      and condim never reach them: a caster that inherits floor friction drags (30 % of Eq. 14.31 lost).
    * The casters touch the floor at rest (bottom at wheel-contact height) and carry about 9 % of the
      weight through their soft contact (default solref 0.02, like a sprung caster). With a 1.4 mm
      gap the chassis rocked from caster to caster whenever the acceleration changed sign, and each
      impact spiked the wheel slip to 14 mm/s; touching casters keep it below 0.4 mm/s.
    * The wheel geoms have priority 0, below the floor's 1: the friction at the wheel-floor contact is
      the floor's, which nhsim.load_model(friction=...) sets by name.
-->
<mujoco model="ddr">
  <default>
    <default class="ddr">
      <joint damping="0"/>
      <geom contype="1" conaffinity="1"/>
      <default class="chassis">
        <geom type="box" rgba="0.80 0.15 0.10 1" mass="0"/>
      </default>
      <default class="wheel">
        <!-- c = 0.02 N m s/rad: Eq. 14.31's viscous damping, implicit in MuJoCo's integrator. -->
        <joint type="hinge" axis="0 1 0" damping="0.02"/>
        <default class="wheel_collision">
          <!-- Ellipsoid (r, r, 0.01) with its thin axis along the axle: one contact point. -->
          <geom type="ellipsoid" size="0.0975 0.0975 0.01" euler="90 0 0" condim="3" priority="0"
                group="3" rgba="0.1 0.1 0.1 0.3" mass="0"/>
        </default>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.0975 0.02" euler="90 0 0" contype="0" conaffinity="0"
                group="1" rgba="0.12 0.12 0.12 1" mass="0"/>
        </default>
      </default>
      <default class="caster">
        <!-- Frictionless ball caster: condim 1 and priority 2 win over the floor. -->
        <geom type="sphere" size="0.025" condim="1" priority="2" rgba="0.6 0.6 0.6 1" mass="0"/>
      </default>
      <default class="motor">
        <!-- Torque motor, gear 1: ctrl is the wheel torque in N m, limited to +-3 N m. -->
        <motor gear="1" ctrllimited="true" ctrlrange="-3 3"/>
      </default>
      <default class="dc_motor">
        <!-- nhsim run --motor dc: each wheel driven by a DC motor through a current-mode driver
             (MuJoCo's dcmotor, input "ff": ctrl is the wheel torque asked for, the driver applies
             V = (R/K) tau + K w, clamped to the 12 V supply). Datasheet class: Pioneer 3-DX drive,
             12 V permanent-magnet motor, 38.3:1 gearhead; motor stall torque 0.25 N m and no-load
             speed 590 rad/s (5 630 rpm) at 12 V. Referred to the wheel through the gearhead (lossless,
             rotor inertia not modelled), which keeps ctrl and the moment arms in wheel torque:
               stall torque 0.25 x 38.3 = 9.575 N m, no-load speed 590 / 38.3 = 15.40 rad/s (1.50 m/s),
               K = 12 / 15.40 = 0.779 V s/rad, R = K 12 / 9.575 = 0.977 Ohm,
               back-EMF damping K^2/R = 9.575 / 15.40 = 0.622 N m s/rad.
             Driven open-loop by a voltage, a wheel sees Eq. 14.31's c = 0.02 (bearings, the joint's
             damping) + 0.622; the driver cancels the back-EMF until the supply runs out: at 1.2 m/s
             (12.3 rad/s) the wheel gets at most 1.93 N m. -->
        <dcmotor gear="1" nominal="12 9.575 15.4" input="ff" controller="0 0 0 0 0 12"
                 ctrllimited="true" ctrlrange="-3 3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" childclass="ddr" pos="0 0 0.0975">
      <freejoint name="root"/>
      <!-- 8.0 kg chassis box 0.40 x 0.24 x 0.15 m, centre of mass over the axle midpoint:
           Ixx = m(w^2+h^2)/12, Iyy = m(l^2+h^2)/12, Izz = m(l^2+w^2)/12. -->
      <inertial pos="0 0 0.03" mass="8.0" diaginertia="0.05340 0.12167 0.14507"/>
      <geom name="chassis_body" class="chassis" size="0.20 0.12 0.075" pos="0 0 0.03"/>
      <geom name="front_caster" class="caster" pos="0.17 0 -0.0725"/>
      <geom name="rear_caster" class="caster" pos="-0.17 0 -0.0725"/>
      <site name="axle_midpoint" pos="0 0 0" size="0.01" rgba="1 1 0 1" group="4"/>
      <camera name="chase" mode="trackcom" pos="-1.6 0 0.9" xyaxes="0 -1 0 0.45 0 0.9"/>
      <body name="left_wheel" pos="0 0.165 0">
        <!-- Wheel 0.5 kg: spin inertia 0.5 m r^2 = 2.377e-3, transverse 0.25 m r^2 + m w^2/12 = 1.255e-3. -->
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001255 0.002377 0.001255"/>
        <joint name="left_wheel" class="wheel"/>
        <geom name="left_wheel_collision" class="wheel_collision"/>
        <geom name="left_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="right_wheel" pos="0 -0.165 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001255 0.002377 0.001255"/>
        <joint name="right_wheel" class="wheel"/>
        <geom name="right_wheel_collision" class="wheel_collision"/>
        <geom name="right_wheel_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" class="motor" joint="left_wheel"/>
    <motor name="right_motor" class="motor" joint="right_wheel"/>
  </actuator>
</mujoco>

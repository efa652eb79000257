<!--
  Car-like robot: rear-wheel drive, Ackermann-steered front wheels, 1:10 scale (F1TENTH class).
  Spong, Hutchinson & Vidyasagar, Robot Modeling and Control (2nd ed.), Example 14.7: the kinematic
  car q = (x, y, theta, phi), (x, y) the rear axle midpoint, x' = v cos(theta), y' = v sin(theta),
  theta' = v tan(phi) / L, phi' = omega.

  Frame: the chassis body origin is the rear axle midpoint, at wheel-centre height; x forward, z up.
  phi is the angle of the "steering" joint: the servo output that drives both front wheels through
  the linkage (two joint equalities, below). It is the single-track (bicycle) steering angle of the
  chapter's model; each front wheel turns to its own Ackermann angle.

  Parameters (SI units), and where they come from (f1tenth_gym's default vehicle: L = 0.3302 m,
  m = 3.74 kg, lr = 0.17145 m, steering +-0.4189 rad at +-3.2 rad/s, a_max = 9.51 m/s^2):
    L   = 0.33 m           wheelbase, rear axle to front axle
    2c  = 0.26 m           track, front and rear (c = 0.13 m, axle midpoint to wheel centre)
    r   = 0.05 m           wheel radius (1:10 touring-car tyre, 100 mm diameter)
    m   = 3.74 kg          total: chassis 3.24 + 4 wheels x 0.10 + 2 knuckles x 0.04 + servo output 0.02;
                           the centre of mass is 0.169 m ahead of the rear axle (f1tenth: lr = 0.171 m)
    Iw  = 1.25e-4 kg m^2   wheel spin inertia, uniform disk 0.5 m r^2; transverse 0.25 m r^2 + m w^2/12
                           = 7.94e-5 (w = 0.045 m tyre width)
    c_w = 0.002 N m s/rad  viscous damping of each rear wheel joint (motor back-EMF + bearings);
                           front wheels 1e-4 (bearings only)
    J   = 0.1674 kg m^2    yaw inertia about the rear axle midpoint (chassis 0.0381 + 3.24 x 0.165^2, wheels,
                           knuckles and servo output at their hubs)
    tau = +-1.0 N m        rear-wheel torque limit; 2 tau / (m r) = 10.7 m/s^2 (f1tenth a_max 9.51). The rear
                           wheels carry 0.49 of the weight at rest, so at mu = 1 they spin out above
                           mu g 0.49 m r / 2 = 0.45 N m each: the motors can break traction, as a real car's can
    phi limit +-0.4189 rad (24 deg), phi' limit +-3.2 rad/s: f1tenth_gym's steering limits
    servo: kp = 6 N m/rad, kv = 0.05 N m s/rad, torque +-1.2 N m (12 kg cm hobby servo), reflected
           rotor inertia (armature) 1e-4 kg m^2. With the linkage's 2.7e-4 kg m^2 about phi this is
           omega_n = 150 rad/s, damping ratio 0.7: phi lags a ramping setpoint by kv phi'/kp = 8 ms.
  Steering actuator: an integrated-velocity servo (intvelocity) on the steering joint. ctrl is the
    steering rate phi' (rad/s), clamped to +-3.2 rad/s by ctrlrange; MuJoCo integrates it into the
    servo's setpoint (its activation), clamped to +-0.4189 rad by actrange. The rate and angle limits
    are properties of the model; no controller can exceed them. The steering joint's mechanical stop
    is at +-0.45 rad, past the setpoint's range.
  Ackermann coupling (equality/joint, steering -> each knuckle): the exact linkage is
    tan(delta_left) = L tan(phi) / (L - c tan(phi)), tan(delta_right) = L tan(phi) / (L + c tan(phi))
    (both front axles perpendicular to the line to the turning centre on the rear axle line). MuJoCo
    couples joints by quartic polynomials: the coefficients below are the least-squares fit of that
    relation over |phi| <= 0.45 rad. Fit error: at most 1.5e-4 rad within the steering limits, 3.5e-4
    at the stops; the wheels scrub sideways by that angle times the speed (0.15 mm/s at 1 m/s).
    solref 0.004 (2 x timestep) keeps the linkage stiff.
  Contact design (as the DDR's; see ../ddr/ddr.xml and ../../README.md, "Contact"):
    * One contact point per wheel: an ellipsoid of radius r, 2 cm thin across the axle; the cylinder
      is visual only. The steering axis is vertical through the wheel centre, so it passes through the
      contact point: steering at standstill turns the tyre about its contact normal, which a condim 3
      contact does not resist (no torsional friction), and no aligning moment arises.
    * condim 3: sliding friction only, no rolling resistance.
    * Wheel geoms have priority 0, below the floor's 1: the wheel-floor friction is the floor's,
      which nhsim.load_model(friction=...) sets by name.
    * Collision filtering: every geom of the car has conaffinity 0 and contype 1, the floor both 1, so
      the car's geoms touch the floor and never each other (the front wheels sit inside the chassis
      outline; a grandchild body is not excluded from contact with the chassis by MuJoCo).
-->
<mujoco model="car">
  <default>
    <default class="car">
      <joint damping="0"/>
      <geom contype="1" conaffinity="0"/>
      <default class="chassis">
        <geom type="box" rgba="0.80 0.15 0.10 1" mass="0"/>
      </default>
      <default class="knuckle">
        <!-- Steering knuckle: hinge about the vertical through the wheel centre. -->
        <joint type="hinge" axis="0 0 1"/>
        <geom type="box" size="0.012 0.012 0.012" rgba="0.55 0.55 0.55 1" contype="0" mass="0"/>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0"/>
        <default class="rear_wheel">
          <!-- c_w = 0.002 N m s/rad, implicit in MuJoCo's integrator. -->
          <joint damping="0.002"/>
        </default>
        <default class="front_wheel">
          <joint damping="0.0001"/>
        </default>
        <default class="wheel_collision">
          <!-- Ellipsoid (r, r, 0.01) with its thin axis along the axle: one contact point. -->
          <geom type="ellipsoid" size="0.05 0.05 0.01" euler="90 0 0" condim="3" priority="0"
                group="3" rgba="0.1 0.1 0.1 0.3" mass="0"/>
        </default>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.05 0.0225" euler="90 0 0" contype="0" group="1"
                rgba="0.12 0.12 0.12 1" mass="0"/>
        </default>
      </default>
      <default class="motor">
        <!-- Torque motor, gear 1: ctrl is the rear-wheel torque in N m, limited to +-1 N m. -->
        <motor gear="1" ctrllimited="true" ctrlrange="-1 1"/>
      </default>
      <default class="dc_motor">
        <!-- nhsim run --motor dc: each rear wheel driven by a DC motor through a current-mode driver
             (MuJoCo's dcmotor, input "ff": ctrl is the wheel torque asked for, clamped by the supply).
             Not one vendor's datasheet: a drive of the F1TENTH class sized from its published figures,
             referred to the wheel through the gearing: a 3S LiPo supply (11.1 V), no-load speed at the
             wheel 400 rad/s (the class's 20 m/s top speed on r = 0.05 m), stall torque 2 N m per rear
             wheel (twice the 1 N m the torque layers ask at most):
               K = 11.1 / 400 = 0.02775 V s/rad, R = K 11.1 / 2 = 0.154 Ohm, K^2/R = 0.005 N m s/rad.
             The full 1 N m is there up to 200 rad/s (10 m/s); above, the supply limits it. -->
        <dcmotor gear="1" nominal="11.1 2 400" input="ff" controller="0 0 0 0 0 11.1"
                 ctrllimited="true" ctrlrange="-1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" childclass="car" pos="0 0 0.05">
      <freejoint name="root"/>
      <!-- 3.24 kg chassis box 0.34 x 0.16 x 0.06 m centred 0.165 m ahead of the rear axle, 3 cm up:
           Ixx = m(w^2+h^2)/12, Iyy = m(l^2+h^2)/12, Izz = m(l^2+w^2)/12. -->
      <inertial pos="0.165 0 0.03" mass="3.24" diaginertia="0.007884 0.032184 0.038124"/>
      <geom name="chassis_body" class="chassis" size="0.17 0.08 0.03" pos="0.165 0 0.03"/>
      <site name="rear_axle_midpoint" pos="0 0 0" size="0.01" rgba="1 1 0 1" group="4"/>
      <site name="rear_left_hub" pos="0 0.13 0" size="0.008" group="4"/>
      <site name="rear_right_hub" pos="0 -0.13 0" size="0.008" group="4"/>
      <camera name="chase" mode="trackcom" pos="-1.0 0 0.6" xyaxes="0 -1 0 0.5 0 0.87"/>

      <body name="rear_left_wheel" pos="0 0.13 0">
        <inertial pos="0 0 0" mass="0.10" diaginertia="7.9375e-5 1.25e-4 7.9375e-5"/>
        <joint name="rear_left_wheel" class="rear_wheel"/>
        <geom name="rear_left_wheel_collision" class="wheel_collision"/>
        <geom name="rear_left_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="rear_right_wheel" pos="0 -0.13 0">
        <inertial pos="0 0 0" mass="0.10" diaginertia="7.9375e-5 1.25e-4 7.9375e-5"/>
        <joint name="rear_right_wheel" class="rear_wheel"/>
        <geom name="rear_right_wheel_collision" class="wheel_collision"/>
        <geom name="rear_right_wheel_visual" class="wheel_visual"/>
      </body>

      <!-- Servo output at the front axle midpoint: its angle is phi. 0.02 kg, armature 1e-4 kg m^2
           (the gear train's reflected rotor inertia). -->
      <body name="steering" pos="0.33 0 0.02">
        <inertial pos="0 0 0" mass="0.02" diaginertia="2e-6 2e-6 2e-6"/>
        <!-- range in degrees (MJCF's angle unit for joints): +-25.783 deg = +-0.45 rad. The servo's
             ctrlrange and actrange are not converted: rad/s and rad. -->
        <joint name="steering" type="hinge" axis="0 0 1" limited="true" range="-25.783 25.783" armature="1e-4"/>
        <geom name="steering_horn" type="box" size="0.03 0.006 0.004" pos="0.015 0 0" contype="0"
              rgba="0.9 0.6 0.1 1" mass="0"/>
      </body>

      <body name="front_left_knuckle" pos="0.33 0.13 0">
        <!-- Knuckle 0.04 kg, a 24 mm cube: I = m (2 s^2) / 12 = 3.84e-6 about each axis. -->
        <inertial pos="0 0 0" mass="0.04" diaginertia="3.84e-6 3.84e-6 3.84e-6"/>
        <joint name="front_left_steer" class="knuckle"/>
        <geom name="front_left_knuckle" class="knuckle" pos="0 -0.03 0"/>
        <site name="front_left_hub" pos="0 0 0" size="0.008" group="4"/>
        <body name="front_left_wheel">
          <inertial pos="0 0 0" mass="0.10" diaginertia="7.9375e-5 1.25e-4 7.9375e-5"/>
          <joint name="front_left_wheel" class="front_wheel"/>
          <geom name="front_left_wheel_collision" class="wheel_collision"/>
          <geom name="front_left_wheel_visual" class="wheel_visual"/>
        </body>
      </body>
      <body name="front_right_knuckle" pos="0.33 -0.13 0">
        <inertial pos="0 0 0" mass="0.04" diaginertia="3.84e-6 3.84e-6 3.84e-6"/>
        <joint name="front_right_steer" class="knuckle"/>
        <geom name="front_right_knuckle" class="knuckle" pos="0 0.03 0"/>
        <site name="front_right_hub" pos="0 0 0" size="0.008" group="4"/>
        <body name="front_right_wheel">
          <inertial pos="0 0 0" mass="0.10" diaginertia="7.9375e-5 1.25e-4 7.9375e-5"/>
          <joint name="front_right_wheel" class="front_wheel"/>
          <geom name="front_right_wheel_collision" class="wheel_collision"/>
          <geom name="front_right_wheel_visual" class="wheel_visual"/>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- delta_left = 1.001288 phi + 0.395110 phi^2 + 0.125510 phi^3 - 0.091948 phi^4 (Ackermann fit). -->
    <joint name="ackermann_left" joint1="front_left_steer" joint2="steering"
           polycoef="0 1.001288 0.395110 0.125510 -0.091948" solref="0.004 1"/>
    <joint name="ackermann_right" joint1="front_right_steer" joint2="steering"
           polycoef="0 1.001288 -0.395110 0.125510 0.091948" solref="0.004 1"/>
  </equality>

  <actuator>
    <motor name="rear_left_motor" class="motor" joint="rear_left_wheel"/>
    <motor name="rear_right_motor" class="motor" joint="rear_right_wheel"/>
    <!-- ctrl = phi' setpoint rate (rad/s); activation = phi setpoint (rad). -->
    <intvelocity name="steering_servo" joint="steering" kp="6" kv="0.05" ctrllimited="true"
                 ctrlrange="-3.2 3.2" actlimited="true" actrange="-0.4189 0.4189" forcelimited="true"
                 forcerange="-1.2 1.2"/>
  </actuator>

  <sensor>
    <!-- Linear velocity of each point in its body's frame: x along the heading, y to the left. -->
    <velocimeter name="rear_axle_velocity" site="rear_axle_midpoint"/>
    <velocimeter name="rear_left_hub_velocity" site="rear_left_hub"/>
    <velocimeter name="rear_right_hub_velocity" site="rear_right_hub"/>
    <velocimeter name="front_left_hub_velocity" site="front_left_hub"/>
    <velocimeter name="front_right_hub_velocity" site="front_right_hub"/>
  </sensor>
</mujoco>

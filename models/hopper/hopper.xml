<!--
  Hopping robot in flight (Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, 2nd ed.,
  Example 14.8), q = (psi, ell, theta): a body and a telescoping leg, in the plane, in free flight.

  Structure (planar, the x-z plane; every hinge turns about -y, so positive angles are
  counterclockwise seen by the "side" camera, which looks along +y with x right and z up):
    torso_x, torso_z   slides: the torso's position in the plane (free: nothing holds the robot)
    torso_pitch        hinge: theta, the torso's angle
    hip                hinge at the torso's centre of mass: psi, the leg's angle from the torso
    leg_slide          slide along the leg (turned by psi): ell, the leg extension
  The leg's mass is its foot, at distance d + ell from the hip; the rod drawn from the foot up through
  the hip bearing is visual only (the leg slides through the hip, as on Raibert's hoppers).
  No gravity (scene.xml) and no contact (every geom has contype = conaffinity = 0): the flight phase.
  Nothing outside the robot exerts a force on it, so its linear and angular momentum are conserved;
  the robot starts at rest, so both stay zero.

  Zero angular momentum about the centre of mass is Example 14.8's constraint. For two bodies, the
  torso (mass m_b, inertia I about its centre of mass, which is the hip) and the foot (mass m_l,
  inertia I_l about its own centre), at relative distance rho = ell + d:
      I theta' + (mu rho^2 + I_l)(theta' + psi') = 0,   mu = m_b m_l / (m_b + m_l),
  the book's I theta' + m (ell + d)^2 (theta' + psi') = 0 with m = mu, the reduced mass, and I_l = 0
  (nhsim/kinematics_hopper.py carries I_l, 0.3 % of mu rho^2 here).

  Parameters (SI units):
    m_b = 10.0 kg          torso, box 0.40 x 0.30 x 0.30 m: I = m_b (0.40^2 + 0.30^2)/12 = 0.20833 kg m^2
    m_l = 1.0 kg           foot, sphere of radius 0.04 m: I_l = 2/5 m_l 0.04^2 = 6.4e-4 kg m^2
    mu  = 0.90909 kg       reduced mass m_b m_l / (m_b + m_l)
    d   = 0.50 m           hip to foot at ell = 0
    ell in [-0.05, 0.35] m leg stroke (joint limit); psi in [-75, 75] deg = [-1.309, 1.309] rad
    hip torque  +-10 N m   leg force +-60 N
  Joint limits and actuators act between torso and leg (internal forces): they conserve momentum.
  No joint damping: nothing but the integrator (RK4, 1 ms; scene.xml) changes the momentum.
-->
<mujoco model="hopper">
  <default>
    <default class="hopper">
      <geom contype="0" conaffinity="0" mass="0" group="1"/>
      <joint damping="0"/>
      <default class="planar_slide">
        <joint type="slide" limited="false"/>
      </default>
      <default class="planar_hinge">
        <joint type="hinge" axis="0 -1 0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="torso" childclass="hopper" pos="0 0 1.0">
      <joint name="torso_x" class="planar_slide" axis="1 0 0"/>
      <joint name="torso_z" class="planar_slide" axis="0 0 1"/>
      <joint name="torso_pitch" class="planar_hinge"/>
      <!-- Box 0.40 x 0.30 x 0.30 m, 10 kg: Ixx = m(0.3^2 + 0.3^2)/12, Iyy = Izz = m(0.4^2 + 0.3^2)/12. -->
      <inertial pos="0 0 0" mass="10.0" diaginertia="0.15 0.208333 0.208333"/>
      <geom name="torso_box" type="box" size="0.20 0.15 0.15" rgba="0.80 0.15 0.10 0.9"/>
      <geom name="hip_bearing" type="cylinder" size="0.05 0.16" euler="90 0 0" rgba="0.3 0.3 0.3 1"/>
      <site name="hip" pos="0 0 0" size="0.015" rgba="1 1 0 1" group="4"/>
      <camera name="side" pos="0 -4.0 0" xyaxes="1 0 0 0 0 1" mode="trackcom"/>
      <body name="leg" pos="0 0 0">
        <joint name="hip" class="planar_hinge" limited="true" range="-75 75"/>  <!-- degrees: +-1.309 rad -->
        <joint name="leg_slide" type="slide" axis="0 0 -1" limited="true" range="-0.05 0.35"/>
        <!-- The foot: 1 kg sphere of radius 0.04 m, 0.50 m below the hip at ell = 0. -->
        <inertial pos="0 0 -0.5" mass="1.0" diaginertia="0.00064 0.00064 0.00064"/>
        <geom name="foot" type="sphere" size="0.04" pos="0 0 -0.5" rgba="0.15 0.15 0.15 1"/>
        <geom name="leg_rod" type="capsule" fromto="0 0 -0.5 0 0 0.40" size="0.015" rgba="0.7 0.7 0.7 1"/>
        <site name="foot_tip" pos="0 0 -0.54" size="0.01" rgba="0 1 1 1" group="4"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="hip_motor" joint="hip" gear="1" ctrllimited="true" ctrlrange="-10 10"/>
    <motor name="leg_actuator" joint="leg_slide" gear="1" ctrllimited="true" ctrlrange="-60 60"/>
  </actuator>

  <!-- The angular momentum of the whole robot about its centre of mass (world frame), which the
       plants record along the pitch axis: MuJoCo's mj_subtreeVel, computed with the velocity stage on
       one MjData and on a mujoco.batch alike (a sensor only reads; the physics is unchanged). -->
  <sensor>
    <subtreeangmom name="angular_momentum" body="torso"/>
  </sensor>
</mujoco>

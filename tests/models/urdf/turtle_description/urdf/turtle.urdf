<?xml version="1.0"?>
<!--
  tests/models/urdf/turtle.urdf in a ROS package layout: its mesh is package://turtle_description/meshes/base.obj,
  found above this file (the folder turtle_description), or with --package-path tests/models/urdf for a copy
  elsewhere. A TurtleBot-class differential drive (TurtleBot3 Burger proportions), written for tests/test_urdf.py
  as a ROS user would: no floor, no actuators, no MuJoCo elements.
    base_footprint  the root link, on the ground (empty)
    base_link       1.0 kg, collision and visual the package mesh (a 0.14 x 0.14 x 0.143 m box),
                    its centre of mass 32 mm behind the axle, 60 mm up
    wheels          two continuous joints at y = +-0.08 m (track 0.16 m), r = 0.033 m, 18 mm wide,
                    28.5 g; effort limit 1.5 N m (a Dynamixel XL430's stall torque), velocity limit
                    6.67 rad/s (0.22 m/s), viscous damping 0.002 N m s/rad
    caster          a 9 mm sphere 81 mm behind the axle, on a fixed joint, touching the ground
-->
<robot name="turtle">
  <link name="base_footprint"/>

  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.010" rpy="0 0 0"/>
  </joint>

  <link name="base_link">
    <visual>
      <origin xyz="-0.032 0 0.070" rpy="0 0 0"/>
      <geometry><mesh filename="package://turtle_description/meshes/base.obj"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.032 0 0.070" rpy="0 0 0"/>
      <geometry><mesh filename="package://turtle_description/meshes/base.obj"/></geometry>
    </collision>
    <inertial>
      <origin xyz="-0.032 0 0.050" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="3.337e-03" ixy="0" ixz="0" iyy="3.337e-03" iyz="0" izz="3.267e-03"/>
    </inertial>
  </link>

  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.08 0.023" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1.5" velocity="6.67"/>
    <dynamics damping="0.002"/>
  </joint>

  <link name="wheel_left_link">
    <visual>
      <geometry><cylinder length="0.018" radius="0.033"/></geometry>
    </visual>
    <collision>
      <geometry><cylinder length="0.018" radius="0.033"/></geometry>
    </collision>
    <inertial>
      <mass value="0.0285"/>
      <inertia ixx="1.1175e-05" ixy="0" ixz="0" iyy="1.1175e-05" iyz="0" izz="2.0713e-05"/>
    </inertial>
  </link>

  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.08 0.023" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1.5" velocity="6.67"/>
    <dynamics damping="0.002"/>
  </joint>

  <link name="wheel_right_link">
    <visual>
      <geometry><cylinder length="0.018" radius="0.033"/></geometry>
    </visual>
    <collision>
      <geometry><cylinder length="0.018" radius="0.033"/></geometry>
    </collision>
    <inertial>
      <mass value="0.0285"/>
      <inertia ixx="1.1175e-05" ixy="0" ixz="0" iyy="1.1175e-05" iyz="0" izz="2.0713e-05"/>
    </inertial>
  </link>

  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.081 0 -0.001" rpy="0 0 0"/>
  </joint>

  <link name="caster_back_link">
    <collision>
      <geometry><sphere radius="0.009"/></geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1.6e-07" ixy="0" ixz="0" iyy="1.6e-07" iyz="0" izz="1.6e-07"/>
    </inertial>
  </link>
</robot>

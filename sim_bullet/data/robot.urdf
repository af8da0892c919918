<?xml version="1.0"?>
<!-- Differential-drive robot for the mirror-analysis arena (e-puck sized).
     Chassis: cylinder r = 0.045 m (1.5 paper units); two driven wheels r = 0.02 m (sphere
     collision shapes for smooth single-point contact) on the axle
     through the chassis centre (the state point); two frictionless ball casters (front and rear) so
     the chassis cannot pitch when a step starts or brakes.
     The base frame origin is the midpoint of the wheel axle, 0.02 m above the floor. -->
<robot name="diffbot">
  <link name="chassis">
    <inertial>
      <origin xyz="0 0 0.004"/>
      <mass value="0.3"/>
      <inertia ixx="6.0e-5" ixy="0" ixz="0" iyy="6.0e-5" iyz="0" izz="9.7e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.012"/>
      <geometry><cylinder radius="0.045" length="0.03"/></geometry>
      <material name="blue"><color rgba="0.2 0.3 0.8 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.038 0 0.03"/>
      <geometry><box size="0.012 0.012 0.006"/></geometry>
      <material name="white"><color rgba="1 1 1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.012"/>
      <geometry><cylinder radius="0.045" length="0.03"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="8.0e-6" ixy="0" ixz="0" iyy="8.0e-6" iyz="0" izz="8.0e-6"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.02" length="0.006"/></geometry>
      <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <link name="right_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="8.0e-6" ixy="0" ixz="0" iyy="8.0e-6" iyz="0" izz="8.0e-6"/>
    </inertial>
    <visual>
      <origin rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.02" length="0.006"/></geometry>
      <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <link name="rear_caster">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1.0e-7" ixy="0" ixz="0" iyy="1.0e-7" iyz="0" izz="1.0e-7"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
  </link>
  <link name="front_caster">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1.0e-7" ixy="0" ixz="0" iyy="1.0e-7" iyz="0" izz="1.0e-7"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.008"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="chassis"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.025 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="chassis"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.025 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="chassis"/>
    <child link="rear_caster"/>
    <origin xyz="-0.032 0 -0.012"/>
  </joint>
  <joint name="front_caster_joint" type="fixed">
    <parent link="chassis"/>
    <child link="front_caster"/>
    <origin xyz="0.032 0 -0.012"/>
  </joint>
</robot>

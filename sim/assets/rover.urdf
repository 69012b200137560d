<?xml version="1.0"?>
<!-- A differential-drive rover laid out like a TurtleBot3 Burger: two driven wheels of radius
  0.033 m, 0.160 m apart, on the base's y axis; a low-friction caster sphere behind; the tether
  anchor on top. Body frame FLU; the base link's origin is on the wheel axle, so the base sits
  at z = wheel_radius when resting on flat ground.

  The URDF masses (base 2.8 kg, wheels 0.08 kg each, caster 0.04 kg) add up to 3 kg, the paper's
  rover (§6.1); World rescales the base to RoverParams.mass (about 1 kg for the TurtleBot).
  wheel joints: 0 = left (+Y_B), 1 = right (-Y_B).

  The tether anchor (the load cell) sits low, 6 cm above the wheel axle, straight above it: a
  pull towards the caster at the old 16 cm height tipped the base onto the caster, unloaded the
  wheels and let a 7 N pull drag the 3 kg rover backwards at 2 m/s in the paper's wind case.
-->
<robot name="tetherkite_rover">
  <properties wheel_radius="0.033" wheel_separation="0.160" anchor_x="0.0" anchor_y="0.0"
              anchor_z="0.060"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.0094" ixy="0" ixz="0" iyy="0.0094" iyz="0" izz="0.0091"/>
    </inertial>
    <visual>
      <origin xyz="-0.032 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.14"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.032 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.14 0.14 0.12"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.5e-5" ixy="0" ixz="0" iyy="2.5e-5" iyz="0" izz="4.4e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <collision>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
    </collision>
  </link>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="2.5e-5" ixy="0" ixz="0" iyy="2.5e-5" iyz="0" izz="4.4e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
      <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <collision>
      <geometry><cylinder radius="0.033" length="0.018"/></geometry>
    </collision>
  </link>
  <link name="caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="3.6e-6" ixy="0" ixz="0" iyy="3.6e-6" iyz="0" izz="3.6e-6"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.015"/></geometry>
    </collision>
  </link>
  <!-- wheel cylinders' axis is their z: rotate them so z points along the axle (+Y_B) -->
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.080 0" rpy="-1.5707963 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.080 0" rpy="-1.5707963 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster"/>
    <origin xyz="-0.081 0 -0.018" rpy="0 0 0"/>
  </joint>
</robot>

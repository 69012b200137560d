<?xml version="1.0"?>
<!-- A Crazyflie-2.1-sized quadrotor for the paper's experiment (§6.2), flown in the paper's "+"
  layout (same rotor numbering and spin directions as quadrotor.urdf).

  27 g, arm 0.0397 m, inertia diag(1.4e-5, 1.4e-5, 2.17e-5) kg m^2 (the values used by
  gym-pybullet-drones for the cf2). Rotor constants from the same source converted from RPM to
  rad/s: k_f = 3.16e-10 N/rpm^2 * (60 / 2 pi)^2 = 2.88e-8 N s^2, k_m = 7.24e-10 N m s^2;
  max rotor speed 2270 rad/s (thrust-to-weight 2.25).
-->
<robot name="tetherkite_crazyflie">
  <properties arm="0.0397" kf="2.88e-8" km="7.24e-10" max_rotor_speed="2270.0"
              drag_coefficient="1.0" frontal_area="0.0025" tether_attach_z="0.0"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="2.17e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.01"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.25 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.09 0.02"/></geometry>
    </collision>
  </link>
</robot>

<?xml version="1.0"?>
<!-- The paper's quadrotor (Barawkar & Kumar, §3 and §6.1): 1 kg, arm L = 0.12 m, "+" layout.

  Rotors (Eq. 10), body frame FLU, each at arm length L from the centre of mass:
    rotor 0 (paper's 1) at +X_B (front)   spins clockwise seen from above -> drag torque +z
    rotor 1 (paper's 2) at +Y_B (left)    counter-clockwise               -> drag torque -z
    rotor 2 (paper's 3) at -X_B (back)    clockwise                       -> +z
    rotor 3 (paper's 4) at -Y_B (right)   counter-clockwise               -> -z
  Thrust f_i = k_f w_i^2 along +Z_B at the rotor, yaw moment M_i = k_m w_i^2, so that
  roll = L (f2 - f4), pitch = L (f3 - f1), yaw = M1 - M2 + M3 - M4 (paper numbering).

  Inertia: four 0.1 kg motor+prop masses at 0.12 m plus a 0.6 kg 0.1 x 0.1 x 0.05 m core:
    Ixx = Iyy = 2 * 0.1 * 0.12^2 + 0.6/12 * (0.1^2 + 0.05^2) = 0.0035 kg m^2
    Izz = 4 * 0.1 * 0.12^2 + 0.6/12 * (0.1^2 + 0.1^2)        = 0.0068 kg m^2
  k_f = 2.2e-4 N s^2 (the paper's, so that w_h = 124.5 rad/s at F_eq = 13.64 N, Eq. 8);
  k_m = 0.025 m * k_f (a typical drag-to-thrust ratio; the paper gives none);
  max rotor speed 200 rad/s: max thrust 35.2 N, a thrust-to-weight ratio of 3.6.
  The inertial frame is the link frame so LINK_FRAME forces are at body coordinates.
  The tether is attached at the centre of mass, as in the paper's model (Eq. 9 and 10 carry no
  tether moment): 3 cm below it, the pull made a 0.05 N m pitching moment that the paper's PD
  attitude law (Eq. 30-32, no integrator) left as a 0.03 rad pitch error, and the settled tether
  angle fell from 70 to 66 deg in closed loop. (The Crazyflie variant is attached the same way:
  1 cm below its centre, the 0.08 N pull tipped it over under the same PD law.)
-->
<robot name="tetherkite_quadrotor">
  <properties arm="0.12" kf="2.2e-4" km="5.5e-6" max_rotor_speed="200.0"
              drag_coefficient="1.0" frontal_area="0.05" tether_attach_z="0.0"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0035" ixy="0" ixz="0" iyy="0.0035" iyz="0" izz="0.0068"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.05"/></geometry>
      <material name="dark"><color rgba="0.2 0.2 0.25 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.26 0.02 0.01"/></geometry>
      <material name="red"><color rgba="0.8 0.1 0.1 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.26 0.01"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.06"/></geometry>
    </collision>
  </link>
</robot>

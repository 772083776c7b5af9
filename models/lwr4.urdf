<?xml version="1.0"?>
<!--
  KUKA LWR IV, written for ca from the published kinematic data (SPEC section 4):
  joint offsets along z 0.11, 0.2005, 0.20, 0.20, 0.20, 0.19, 0.078 m; axes z, -y, z, y, z, -y, z;
  position limits +-170 deg (A1 A3 A5 A7), +-120 deg (A2 A4 A6); velocity limits
  110, 110, 128, 128, 204, 184, 184 deg/s; effort limits 176, 176, 100, 100, 100, 38, 38 N m.
  All link frames are parallel at q = 0; the flange (lwr_link_7) is 1.1785 m above the base.
  Collision and visual geometry: each capsule is a cylinder along the link z axis with a sphere
  at each end (radius 0.07 m, flange 0.04 m); ca-kin turns each cylinder into one capsule.
  Inertial values are APPROXIMATE (total mass about 16 kg as in the datasheet; the split over
  the links and the solid-cylinder inertias are estimates, good enough for visualisation and
  simulation, not for identification-grade dynamics).
-->
<robot name="kuka_lwr4">
  <material name="lwr_orange"><color rgba="1.0 0.5 0.0 1.0"/></material>
  <material name="lwr_grey"><color rgba="0.6 0.6 0.6 1.0"/></material>
  <link name="lwr_link_0">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.002600" ixy="0" ixz="0" iyy="0.002600" iyz="0" izz="0.004900"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.03"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_1" type="revolute">
    <parent link="lwr_link_0"/>
    <child link="lwr_link_1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="176" velocity="1.9198621772"/>
  </joint>
  <link name="lwr_link_1">
    <inertial>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.012353" ixy="0" ixz="0" iyy="0.012353" iyz="0" izz="0.006615"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2005"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.2005" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2005"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2005" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_2" type="revolute">
    <parent link="lwr_link_1"/>
    <child link="lwr_link_2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="176" velocity="1.9198621772"/>
  </joint>
  <link name="lwr_link_2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.012308" ixy="0" ixz="0" iyy="0.012308" iyz="0" izz="0.006615"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_3" type="revolute">
    <parent link="lwr_link_2"/>
    <child link="lwr_link_3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="100" velocity="2.2340214426"/>
  </joint>
  <link name="lwr_link_3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.012308" ixy="0" ixz="0" iyy="0.012308" iyz="0" izz="0.006615"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_4" type="revolute">
    <parent link="lwr_link_3"/>
    <child link="lwr_link_4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="100" velocity="2.2340214426"/>
  </joint>
  <link name="lwr_link_4">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.012308" ixy="0" ixz="0" iyy="0.012308" iyz="0" izz="0.006615"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_5" type="revolute">
    <parent link="lwr_link_4"/>
    <child link="lwr_link_5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="100" velocity="3.5604716741"/>
  </joint>
  <link name="lwr_link_5">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.007197" ixy="0" ixz="0" iyy="0.007197" iyz="0" izz="0.004165"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.19"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.19"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.19" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_6" type="revolute">
    <parent link="lwr_link_5"/>
    <child link="lwr_link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" effort="38" velocity="3.2114058237"/>
  </joint>
  <link name="lwr_link_6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.003136" ixy="0" ixz="0" iyy="0.003136" iyz="0" izz="0.003136"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="lwr_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <joint name="lwr_joint_7" type="revolute">
    <parent link="lwr_link_6"/>
    <child link="lwr_link_7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" effort="38" velocity="3.2114058237"/>
  </joint>
  <link name="lwr_link_7">
    <inertial>
      <origin xyz="0 0 -0.049" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000128" ixy="0" ixz="0" iyy="0.000128" iyz="0" izz="0.000240"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.049" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.018"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.058" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="lwr_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.049" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.018"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.058" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
  </link>
  <!-- Tool frame: zero offset from the flange; change this origin for a mounted tool. -->
  <link name="lwr_tool"/>
  <joint name="lwr_tool_joint" type="fixed">
    <parent link="lwr_link_7"/>
    <child link="lwr_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>

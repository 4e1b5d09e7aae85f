<?xml version="1.0"?>
<!-- Flexiv Rizon 4, kinematics only, with primitive geometry (spheres at the joints, cylinders
     along the links) for offline use. Joint origins, axes, position/velocity/effort limits and link
     masses are the manufacturer's published figures (flexiv_description, Apache-2.0, and the
     Flexiv RDK). Link inertias are NOT the manufacturer's: each is a
     placeholder solid sphere of the link's mass (radius 0.1 m) at the link origin; this model is for
     kinematics, not dynamics. Real meshes: robot_descriptions' rizon4_description. -->
<robot name="rizon4">
  <material name="light"><color rgba="0.85 0.85 0.88 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="flange"><color rgba="0.75 0.35 0.15 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.070"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0 0 0.0775" rpy="0 0 0"/><geometry><cylinder radius="0.0560" length="0.155"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.0775" rpy="0 0 0"/><geometry><cylinder radius="0.070" length="0.155"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.8"/><inertia ixx="0.0152" ixy="0" ixz="0" iyy="0.0152" iyz="0" izz="0.0152"/></inertial>
  </link>
  <link name="link1">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.062"/></geometry><material name="light"/></visual>
    <visual><origin xyz="0 0.015 0.105" rpy="0 0.1418970546041639 1.570796326794897"/><geometry><cylinder radius="0.0496" length="0.212132"/></geometry><material name="light"/></visual>
    <collision><origin xyz="0 0.015 0.105" rpy="0 0.1418970546041639 1.570796326794897"/><geometry><cylinder radius="0.062" length="0.212132"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="3.6"/><inertia ixx="0.0144" ixy="0" ixz="0" iyy="0.0144" iyz="0" izz="0.0144"/></inertial>
  </link>
  <link name="link2">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.058"/></geometry><material name="light"/></visual>
    <visual><origin xyz="0 0.0175 0.1025" rpy="0 0.1691012260013771 1.570796326794897"/><geometry><cylinder radius="0.0464" length="0.207966"/></geometry><material name="light"/></visual>
    <collision><origin xyz="0 0.0175 0.1025" rpy="0 0.1691012260013771 1.570796326794897"/><geometry><cylinder radius="0.058" length="0.207966"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.7"/><inertia ixx="0.0108" ixy="0" ixz="0" iyy="0.0108" iyz="0" izz="0.0108"/></inertial>
  </link>
  <link name="link3">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.054"/></geometry><material name="light"/></visual>
    <visual><origin xyz="-0.01 -0.015 0.095" rpy="0 0.1875359514874935 -2.158798930342464"/><geometry><cylinder radius="0.0432" length="0.193391"/></geometry><material name="light"/></visual>
    <collision><origin xyz="-0.01 -0.015 0.095" rpy="0 0.1875359514874935 -2.158798930342464"/><geometry><cylinder radius="0.054" length="0.193391"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.4"/><inertia ixx="0.0096" ixy="0" ixz="0" iyy="0.0096" iyz="0" izz="0.0096"/></inertial>
  </link>
  <link name="link4">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.050"/></geometry><material name="light"/></visual>
    <visual><origin xyz="-0.01 0.0125 0.0975" rpy="0 0.1627308492578775 2.245537269018449"/><geometry><cylinder radius="0.0400" length="0.197611"/></geometry><material name="light"/></visual>
    <collision><origin xyz="-0.01 0.0125 0.0975" rpy="0 0.1627308492578775 2.245537269018449"/><geometry><cylinder radius="0.050" length="0.197611"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.4"/><inertia ixx="0.0096" ixy="0" ixz="0" iyy="0.0096" iyz="0" izz="0.0096"/></inertial>
  </link>
  <link name="link5">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.046"/></geometry><material name="light"/></visual>
    <visual><origin xyz="0 0.015 0.095" rpy="0 0.1566018769820154 1.570796326794897"/><geometry><cylinder radius="0.0368" length="0.192354"/></geometry><material name="light"/></visual>
    <collision><origin xyz="0 0.015 0.095" rpy="0 0.1566018769820154 1.570796326794897"/><geometry><cylinder radius="0.046" length="0.192354"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.3"/><inertia ixx="0.0092" ixy="0" ixz="0" iyy="0.0092" iyz="0" izz="0.0092"/></inertial>
  </link>
  <link name="link6">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.044"/></geometry><material name="light"/></visual>
    <visual><origin xyz="-0.0075 0.0365 0.055" rpy="0 0.5954661705543001 1.773454995942373"/><geometry><cylinder radius="0.0352" length="0.132868"/></geometry><material name="light"/></visual>
    <collision><origin xyz="-0.0075 0.0365 0.055" rpy="0 0.5954661705543001 1.773454995942373"/><geometry><cylinder radius="0.044" length="0.132868"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.2"/><inertia ixx="0.0088" ixy="0" ixz="0" iyy="0.0088" iyz="0" izz="0.0088"/></inertial>
  </link>
  <link name="link7">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.038"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0 0 0.0405" rpy="0 0 0"/><geometry><cylinder radius="0.0304" length="0.081"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.0405" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.081"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.8"/><inertia ixx="0.0032" ixy="0" ixz="0" iyy="0.0032" iyz="0" izz="0.0032"/></inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.155" rpy="0 0 -3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8798" upper="2.8798" velocity="2.0944" effort="123"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.03 0.21" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3562" upper="2.3562" velocity="2.0944" effort="123"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0.035 0.205" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" velocity="2.4435" effort="64"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="-0.02 -0.03 0.19" rpy="0 0 -3.141592653589793"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9548" upper="2.7751" velocity="2.4435" effort="64"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="-0.02 0.025 0.195" rpy="0 0 -3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" velocity="4.8869" effort="39"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0.03 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.4835" upper="4.6251" velocity="4.8869" effort="39"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="-0.015 0.073 0.11" rpy="0 -1.570796326794897 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543" upper="3.0543" velocity="4.8869" effort="39"/>
  </joint>
  <link name="flange">
    <visual><origin xyz="0 0 -0.005" rpy="0 0 0"/><geometry><cylinder radius="0.032" length="0.010"/></geometry><material name="flange"/></visual>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="link7"/><child link="flange"/>
    <origin xyz="0 0 0.081" rpy="0 0 -3.141592653589793"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!--
  Planar two-link acrobot of pinhop (the robot of the paper in shared/paper.md).
  link1 runs from the foot (its frame origin, the paper's point O) to the elbow along its
  local +x axis; link2 runs from the elbow to the tip along its local +x axis.
  Joint axes are (0, -1, 0): with x to the right and z up, +y points into the picture,
  so a positive joint angle is counter-clockwise in the x-z plane.
  The planar floating base (x, z, theta1) is added by pinhop at load time.
  Default parameters: two identical uniform rods, 1 kg and 1 m each
  (inertia about the CoM m*l^2/12), elbow torque limit 80 N*m (the stance swing of the nominal lift-off peaks near 60 N*m),
  elbow speed limit 20 rad/s (about 190 rpm: a geared servo of this torque class; the gait
  planner keeps |theta2dot| within it).
-->
<robot name="acrobot">
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="blue"><color rgba="0.15 0.35 0.8 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="dark"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-100" upper="100" effort="80.0" velocity="20"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="1.0"/></geometry>
      <material name="orange"><color rgba="0.9 0.45 0.1 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="dark"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>

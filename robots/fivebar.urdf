<?xml version="1.0"?>
<!-- Planar five-bar 'fivebar' written by pinfivebar. The loop closure and
     the motors are declared in the sidecar YAML beside this file. -->
<robot name="fivebar">
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.016" rpy="0 0 0"/>
      <geometry>
        <box size="0.032 0.032 0.008"/>
      </geometry>
      <material name="base_colour">
        <color rgba="0.35 0.35 0.38 1.0"/>
      </material>
    </visual>
  </link>
  <link name="proximal_left">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0.0" rpy="0 0 0"/>
      <geometry>
        <box size="0.2 0.016 0.008"/>
      </geometry>
      <material name="proximal_left_colour">
        <color rgba="0.12 0.47 0.71 1.0"/>
      </material>
    </visual>
  </link>
  <link name="distal_left">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0.0096" rpy="0 0 0"/>
      <geometry>
        <box size="0.2 0.016 0.008"/>
      </geometry>
      <material name="distal_left_colour">
        <color rgba="0.4 0.7 0.9 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip_left"/>
  <joint name="motor_left" type="revolute">
    <parent link="base"/>
    <child link="proximal_left"/>
    <origin xyz="-0.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5.0" velocity="20.0"/>
  </joint>
  <joint name="passive_left" type="revolute">
    <parent link="proximal_left"/>
    <child link="distal_left"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="20.0"/>
  </joint>
  <joint name="tip_left_fixed" type="fixed">
    <parent link="distal_left"/>
    <child link="tip_left"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <link name="proximal_right">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 -0.0096" rpy="0 0 0"/>
      <geometry>
        <box size="0.2 0.016 0.008"/>
      </geometry>
      <material name="proximal_right_colour">
        <color rgba="0.85 0.33 0.1 1.0"/>
      </material>
    </visual>
  </link>
  <link name="distal_right">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0 0.0192" rpy="0 0 0"/>
      <geometry>
        <box size="0.2 0.016 0.008"/>
      </geometry>
      <material name="distal_right_colour">
        <color rgba="0.98 0.62 0.25 1.0"/>
      </material>
    </visual>
  </link>
  <link name="tip_right"/>
  <joint name="motor_right" type="revolute">
    <parent link="base"/>
    <child link="proximal_right"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="5.0" velocity="20.0"/>
  </joint>
  <joint name="passive_right" type="revolute">
    <parent link="proximal_right"/>
    <child link="distal_right"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="20.0"/>
  </joint>
  <joint name="tip_right_fixed" type="fixed">
    <parent link="distal_right"/>
    <child link="tip_right"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>

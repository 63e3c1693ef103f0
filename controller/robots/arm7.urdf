<?xml version="1.0"?>
<!--
  arm7: hand-written, Panda-LIKE 7-DOF anthropomorphic arm (fixed base) used for
  control-law tests. Dimensions and masses are approximate, NOT the Franka model
  (no meshes, cylinder inertias about link axes).
  Joint axes (child frame): joint1 z, joint2 +y, joint3 z, joint4 -y, joint5 z, joint6 -y, joint7 z.
  Zero posture: arm straight up (shoulder 0.333 m, elbow 0.649 m with 0.0825 m forward offset,
  wrist 1.033 m), joint7 frame rotated by pi about x so its z axis (and the tool) point down.
  NOTE: the zero posture is singular (joint1/joint3/joint5 axes coincide); use e.g. the
  "ready" posture q = (0, -0.785, 0, -2.356, 0, 1.571, 0.785).
  Flange = 0.107 m along link7 z; `tool` = 0.1 m past the flange (0.207 m along link7 z).
  Total mass 18.0 kg (base 3.2 kg + links 14.8 kg).
-->
<robot name="arm7">
  <link name="base">
    <inertial>
      <origin xyz="-0.03 0 0.06" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="1.170667e-02" ixy="0" ixz="0" iyy="1.170667e-02" iyz="0" izz="1.296000e-02"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.141" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.096" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="1.367917e-02" ixy="0" ixz="0" iyy="1.367917e-02" iyz="0" izz="6.300000e-03"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.192" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="2.758333e-03" ixy="0" ixz="0" iyy="2.758333e-03" iyz="0" izz="1.250000e-03"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.158" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.04 0 0.09" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="1.080000e-02" ixy="0" ixz="0" iyy="1.080000e-02" iyz="0" izz="5.400000e-03"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0825 0 0.158" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.04 0 0.08" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="1.080000e-02" ixy="0" ixz="0" iyy="1.080000e-02" iyz="0" izz="5.400000e-03"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.0825 0 0.192" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0.01 0.1" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="7.916667e-03" ixy="0" ixz="0" iyy="7.916667e-03" iyz="0" izz="2.500000e-03"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.192" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="2.737500e-03" ixy="0" ixz="0" iyy="2.737500e-03" iyz="0" izz="1.875000e-03"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.088 0 0" rpy="3.141592653589793 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="1.071667e-03" ixy="0" ixz="0" iyy="1.071667e-03" iyz="0" izz="8.100000e-04"/>
    </inertial>
  </link>
  <joint name="tool_fixed" type="fixed">
    <parent link="link7"/>
    <child link="tool"/>
    <origin xyz="0 0 0.207" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>

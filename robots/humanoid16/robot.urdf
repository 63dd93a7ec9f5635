<?xml version="1.0"?>
<!-- stride humanoid16: a 16-DoF humanoid written for this project (1.29 m, 45.2 kg).
     Frames: x forward, y left, z up. Pitch joints turn about +y, so a positive hip pitch swings the
     leg backwards and a positive knee pitch bends the knee; the elbow turns about -y, so a positive
     elbow angle bends the arm forwards. Roll joints turn about +x, yaw joints about +z.
     Limbs are capsules (the <capsule radius length> extension that urdf-rs and Drake accept), feet boxes. -->
<robot name="humanoid16">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.036" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.0416"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.24 0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.24 0.12"/></geometry>
    </collision>
  </link>
  <joint name="torso_fixed" type="fixed">
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="torso"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.16" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.1576" ixy="0" ixz="0" iyy="0.1224" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.16" rpy="0 0 0"/>
      <geometry><box size="0.18 0.26 0.30"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.16" rpy="0 0 0"/>
      <geometry><box size="0.18 0.26 0.30"/></geometry>
    </collision>
  </link>
  <joint name="head_fixed" type="fixed">
    <origin xyz="0 0 0.31" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="head"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00972" ixy="0" ixz="0" iyy="0.00972" iyz="0" izz="0.00972"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </collision>
  </link>
  <joint name="left_hip_roll" type="revolute">
    <origin xyz="0 0.09 -0.06" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="left_hip_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.6" effort="100" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="left_hip_pitch" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="left_hip_roll_link"/>
    <child link="left_hip_pitch_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="0.8" effort="100" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_hip_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="left_hip_yaw" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="left_hip_pitch_link"/>
    <child link="left_thigh"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.4" upper="0.7" effort="60" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0325" ixy="0" ixz="0" iyy="0.0325" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </collision>
  </link>
  <joint name="left_knee" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="120" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_shin">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.01975" ixy="0" ixz="0" iyy="0.01975" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.22"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="left_ankle_pitch" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="left_shin"/>
    <child link="left_ankle_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="15"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000108" ixy="0" ixz="0" iyy="0.000108" iyz="0" izz="0.000108"/>
    </inertial>
  </link>
  <joint name="left_ankle_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="left_ankle_link"/>
    <child link="left_foot"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="40" velocity="15"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000726667" ixy="0" ixz="0" iyy="0.00328667" iyz="0" izz="0.00389333"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.22 0.10 0.03"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.22 0.10 0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_hip_roll" type="revolute">
    <origin xyz="0 -0.09 -0.06" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="right_hip_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.3" effort="100" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="right_hip_pitch" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="right_hip_roll_link"/>
    <child link="right_hip_pitch_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="0.8" effort="100" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_hip_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="right_hip_yaw" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="right_hip_pitch_link"/>
    <child link="right_thigh"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7" upper="0.4" effort="60" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0325" ixy="0" ixz="0" iyy="0.0325" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.05" length="0.20"/></geometry>
    </collision>
  </link>
  <joint name="right_knee" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="120" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_shin">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.01975" ixy="0" ixz="0" iyy="0.01975" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.22"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><capsule radius="0.04" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="right_ankle_pitch" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="right_shin"/>
    <child link="right_ankle_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="15"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.000108" ixy="0" ixz="0" iyy="0.000108" iyz="0" izz="0.000108"/>
    </inertial>
  </link>
  <joint name="right_ankle_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="right_ankle_link"/>
    <child link="right_foot"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="40" velocity="15"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000726667" ixy="0" ixz="0" iyy="0.00328667" iyz="0" izz="0.00389333"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.22 0.10 0.03"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.03 0 -0.045" rpy="0 0 0"/>
      <geometry><box size="0.22 0.10 0.03"/></geometry>
    </collision>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <origin xyz="0 0.175 0.26" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="left_upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="1.0" effort="30" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00827187" ixy="0" ixz="0" iyy="0.00827187" iyz="0" izz="0.00091875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.035" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.035" length="0.18"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.3" effort="20" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005025" ixy="0" ixz="0" iyy="0.005025" iyz="0" izz="0.00045"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.18"/></geometry>
    </collision>
  </link>
  <joint name="right_shoulder_pitch" type="revolute">
    <origin xyz="0 -0.175 0.26" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="right_upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="1.0" effort="30" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.00827187" ixy="0" ixz="0" iyy="0.00827187" iyz="0" izz="0.00091875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.035" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><capsule radius="0.035" length="0.18"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <parent link="right_upper_arm"/>
    <child link="right_forearm"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.3" effort="20" velocity="20"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>
  <link name="right_forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005025" ixy="0" ixz="0" iyy="0.005025" iyz="0" izz="0.00045"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.18"/></geometry>
    </collision>
  </link>
</robot>

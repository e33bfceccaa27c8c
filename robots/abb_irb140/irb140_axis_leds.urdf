<?xml version="1.0"?>
<!--
  ABB IRB 140 (6 kg, 0.81 m), expanded URDF for teachless (no xacro, no meshes).

  Joint origins, axes and position limits: ROS-Industrial abb_experimental
  abb_irb140_support (the xacro macro), as tabulated in ../shared/DESIGN.md. Joint speeds: the
  plain IRB 140 per the ARTE toolbox (200, 200, 260, 360, 360, 450 deg/s). tool0 is the flange
  rotated 90 degrees about y, as ABB defines it (z = flange normal).

  Geometry: boxes and cylinders sized like the real arm (base ~0.4 m square, upper arm
  0.36 m, forearm 0.38 m), for rendering and collision checks. Masses (kg) and centres of mass
  are estimates that total the arm's 98 kg; they drive the gravity-compliance error model.

  End-effector (teachless), the two-LED design: the near-tip clip of irb140_tip_led.urdf (a
  cyan LED 22 mm above the nozzle's tip) and a second clip on the nozzle's body, 100 mm above
  the tip, both LEDs facing along tool0 -x. The two lie along the tool's axis (78 mm apart, 11
  mm closer to it at the lower one), so the cameras see the axis's direction: the arm's
  orientation error, which one LED leaves unseen, is measured from how the two LEDs' positions
  differ from the reported ones. They blink with their own codes (the design's
  [[robot.leds]]). Frames:
    led       - the near-tip LED's emitting centre (fixed to tool0)
    led_upper - the upper LED's emitting centre (fixed to tool0)
    tool_tip  - the nozzle's tip, the TCP (fixed to tool0, 150 mm along z)
-->
<robot name="abb_irb140">
  <material name="abb_orange"><color rgba="1.0 0.43 0.0 1.0"/></material>
  <material name="abb_grey"><color rgba="0.35 0.35 0.38 1.0"/></material>
  <material name="black"><color rgba="0.08 0.08 0.08 1.0"/></material>
  <material name="cyan"><color rgba="0.0 1.0 1.0 1.0"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1.0"/></material>

  <link name="base_link">
    <inertial><origin xyz="-0.03 0 0.05"/><mass value="27.0"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.6"/></inertial>
    <visual><origin xyz="-0.03 0 0.045"/><geometry><box size="0.40 0.36 0.09"/></geometry><material name="abb_grey"/></visual>
    <visual><origin xyz="0 0 0.097"/><geometry><cylinder radius="0.14" length="0.014"/></geometry><material name="abb_grey"/></visual>
    <collision><origin xyz="-0.03 0 0.052"/><geometry><box size="0.40 0.36 0.104"/></geometry></collision>
  </link>

  <link name="link_1">
    <inertial><origin xyz="0.02 0 0.13"/><mass value="28.0"/>
      <inertia ixx="0.4" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.3"/></inertial>
    <visual><origin xyz="0 0 0.09"/><geometry><cylinder radius="0.125" length="0.18"/></geometry><material name="abb_orange"/></visual>
    <visual><origin xyz="0.07 -0.04 0.248" rpy="1.5708 0 0"/><geometry><cylinder radius="0.09" length="0.16"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0.03 0 0.15"/><geometry><box size="0.26 0.26 0.30"/></geometry></collision>
  </link>

  <link name="link_2">
    <inertial><origin xyz="0 -0.11 0.18"/><mass value="14.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.03"/></inertial>
    <visual><origin xyz="0 -0.11 0.18"/><geometry><box size="0.11 0.07 0.46"/></geometry><material name="abb_orange"/></visual>
    <visual><origin xyz="0 -0.07 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.075" length="0.06"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0 -0.10 0.18"/><geometry><box size="0.14 0.10 0.50"/></geometry></collision>
  </link>

  <link name="link_3">
    <inertial><origin xyz="0.01 0 0.02"/><mass value="16.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.075" length="0.20"/></geometry><material name="abb_orange"/></visual>
    <visual><origin xyz="-0.06 0 0.03"/><geometry><box size="0.14 0.14 0.12"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="-0.02 0 0.02"/><geometry><box size="0.22 0.20 0.16"/></geometry></collision>
  </link>

  <!-- Joint 4's frame sits at the wrist centre (on the forearm's axis), so the forearm tube
       reaches back from it towards the elbow. -->
  <link name="link_4">
    <inertial><origin xyz="-0.19 0 0"/><mass value="9.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
    <visual><origin xyz="-0.19 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.055" length="0.30"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="-0.19 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.06" length="0.30"/></geometry></collision>
  </link>

  <link name="link_5">
    <inertial><origin xyz="0.02 0 0"/><mass value="3.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.045" length="0.10"/></geometry><material name="abb_orange"/></visual>
    <collision><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.11"/></geometry></collision>
  </link>

  <link name="link_6">
    <inertial><origin xyz="-0.005 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="-0.007 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.032" length="0.014"/></geometry><material name="black"/></visual>
    <collision><origin xyz="-0.007 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.032" length="0.014"/></geometry></collision>
  </link>

  <link name="tool0"/>

  <!-- The glue nozzle / marker: a body on the flange and a thin tip, 150 mm along tool0 z. -->
  <link name="tool">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.02" length="0.08"/></geometry><material name="white"/></visual>
    <visual><origin xyz="0 0 0.115"/><geometry><cylinder radius="0.006" length="0.07"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.02" length="0.08"/></geometry></collision>
    <!-- The nozzle to its tip; the twin's collision check leaves out its last 3 mm (the felt tip
         that touches the part to draw). -->
    <collision><origin xyz="0 0 0.115"/><geometry><cylinder radius="0.006" length="0.07"/></geometry></collision>
  </link>
  <link name="tool_tip"/>

  <!-- The LED clip, clamped on the nozzle 22 mm above its tip; the LED faces along tool0 -x. -->
  <link name="led_box">
    <inertial><origin xyz="0 0 0"/><mass value="0.02"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.010 0.012 0.012"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.010 0.012 0.012"/></geometry></collision>
  </link>
  <link name="led">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.004"/></geometry><material name="cyan"/></visual>
  </link>

  <!-- The upper clip, clamped on the nozzle's body 100 mm above the tip; its LED faces along
       tool0 -x. -->
  <link name="led_box_upper">
    <inertial><origin xyz="0 0 0"/><mass value="0.02"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.006 0.012 0.012"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.006 0.012 0.012"/></geometry></collision>
  </link>
  <link name="led_upper">
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.004"/></geometry><material name="cyan"/></visual>
  </link>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.104" rpy="0 0 0"/>
    <parent link="base_link"/><child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="100" velocity="3.49065850398866"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.07 0 0.248" rpy="0 0 0"/>
    <parent link="link_1"/><child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5707963267949" upper="1.91986217719376" effort="100" velocity="3.49065850398866"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.360" rpy="0 0 0"/>
    <parent link="link_2"/><child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-4.01425727958696" upper="0.872664625997165" effort="100" velocity="4.53785605518526"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0.380 0 0" rpy="0 0 0"/>
    <parent link="link_3"/><child link="link_4"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.49065850398866" upper="3.49065850398866" effort="100" velocity="6.28318530717959"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_4"/><child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.00712863979348" upper="2.00712863979348" effort="100" velocity="6.28318530717959"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.065 0 0" rpy="0 0 0"/>
    <parent link="link_5"/><child link="link_6"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.98131700797732" upper="6.98131700797732" effort="100" velocity="7.85398163397448"/>
  </joint>
  <joint name="joint_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267949 0"/>
    <parent link="link_6"/><child link="tool0"/>
  </joint>
  <joint name="tool0-tool" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="tool0"/><child link="tool"/>
  </joint>
  <joint name="tool-tool_tip" type="fixed">
    <origin xyz="0 0 0.150" rpy="0 0 0"/>
    <parent link="tool"/><child link="tool_tip"/>
  </joint>
  <joint name="tool0-led_box" type="fixed">
    <origin xyz="-0.011 0 0.128" rpy="0 0 0"/>
    <parent link="tool0"/><child link="led_box"/>
  </joint>
  <!-- The LED's dome stands 3 mm proud of the clip's face, so it is seen whole. -->
  <joint name="led_box-led" type="fixed">
    <origin xyz="-0.008 0 0" rpy="0 0 0"/>
    <parent link="led_box"/><child link="led"/>
  </joint>
  <joint name="tool0-led_box_upper" type="fixed">
    <origin xyz="-0.023 0 0.050" rpy="0 0 0"/>
    <parent link="tool0"/><child link="led_box_upper"/>
  </joint>
  <!-- The upper LED's dome stands 3 mm proud of its clip's face. -->
  <joint name="led_box_upper-led_upper" type="fixed">
    <origin xyz="-0.007 0 0" rpy="0 0 0"/>
    <parent link="led_box_upper"/><child link="led_upper"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- Test fixture of adaptkin: a 3-joint arm with a two-finger tool; finger_b follows finger_a
     through <mimic> (q_b = -1.5 q_a + 0.1). A measured point, tip_b, sits on the mimic finger. -->
<robot name="test_mimic_fingers">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="palm"/>
  <link name="finger_a"/>
  <link name="finger_b"/>
  <link name="tip_a"/>
  <link name="tip_b"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.02 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="palm"/>
    <origin xyz="0.3 0 0.01" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/>
  </joint>
  <joint name="finger_a_joint" type="revolute">
    <parent link="palm"/><child link="finger_a"/>
    <origin xyz="0.1 0.03 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="1" velocity="1"/>
  </joint>
  <joint name="finger_b_joint" type="revolute">
    <parent link="palm"/><child link="finger_b"/>
    <origin xyz="0.1 -0.03 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.0" effort="1" velocity="1"/>
    <mimic joint="finger_a_joint" multiplier="-1.5" offset="0.1"/>
  </joint>
  <joint name="tip_a_joint" type="fixed">
    <parent link="finger_a"/><child link="tip_a"/>
    <origin xyz="0.06 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="tip_b_joint" type="fixed">
    <parent link="finger_b"/><child link="tip_b"/>
    <origin xyz="0.06 0 0.05" rpy="0 0 0"/>
  </joint>
</robot>

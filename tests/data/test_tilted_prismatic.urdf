<?xml version="1.0"?>
<!-- A small arm for the geometric model's edge cases: origins with rpy, a fixed joint between
     moving joints, a prismatic joint, a tilted revolute axis, a continuous joint, a tool frame. -->
<robot name="tilted_prismatic">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0.01 0.02 0.3" rpy="0.1 -0.05 0.2"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="mount" type="fixed">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.05 0 0.1" rpy="0 0.3 0"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0.1 0" rpy="0.02 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.2" upper="0.4" effort="1" velocity="1"/>
  </joint>
  <joint name="tilted" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.2 0 0.05" rpy="0 0 0.4"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.15"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link5"/><child link="tool"/>
    <origin xyz="0.02 0.0 0.1" rpy="0.3 0.2 0.1"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- Test fixture of adaptkin: a torso on a waist joint carrying two 3-joint arms (a tree with
     two branches), and a head camera on the torso. Parameters of waist and base are shared by
     both arms; those of left_* and right_* by one arm only. -->
<robot name="test_two_arm_torso">
  <link name="base_link"/>
  <link name="torso"/>
  <link name="head_camera"/>
  <joint name="waist" type="revolute"><parent link="base_link"/><child link="torso"/>
    <origin xyz="0.02 -0.01 0.6" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="50" velocity="1"/></joint>
  <joint name="head_joint" type="fixed"><parent link="torso"/><child link="head_camera"/>
    <origin xyz="0.1 0 0.5" rpy="0 0.4 0"/></joint>

  <link name="left_l1"/><link name="left_l2"/><link name="left_l3"/><link name="left_tool"/>
  <joint name="left_j1" type="revolute"><parent link="torso"/><child link="left_l1"/>
    <origin xyz="0.05 0.22 0.35" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/></joint>
  <joint name="left_j2" type="revolute"><parent link="left_l1"/><child link="left_l2"/>
    <origin xyz="0 0.055 0.08" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="left_j3" type="revolute"><parent link="left_l2"/><child link="left_l3"/>
    <origin xyz="0.3 0 0.02" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/></joint>
  <joint name="left_tool_joint" type="fixed"><parent link="left_l3"/><child link="left_tool"/>
    <origin xyz="0.25 0.01 -0.03" rpy="0 0 0"/></joint>

  <link name="right_l1"/><link name="right_l2"/><link name="right_l3"/><link name="right_tool"/>
  <joint name="right_j1" type="revolute"><parent link="torso"/><child link="right_l1"/>
    <origin xyz="0.05 -0.22 0.35" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/></joint>
  <joint name="right_j2" type="revolute"><parent link="right_l1"/><child link="right_l2"/>
    <origin xyz="0 -0.055 0.08" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="right_j3" type="revolute"><parent link="right_l2"/><child link="right_l3"/>
    <origin xyz="0.3 0 0.02" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2"/></joint>
  <joint name="right_tool_joint" type="fixed"><parent link="right_l3"/><child link="right_tool"/>
    <origin xyz="0.25 0.01 -0.03" rpy="0 0 0"/></joint>
</robot>

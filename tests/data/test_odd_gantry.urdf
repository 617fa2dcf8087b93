<?xml version="1.0"?>
<robot name="odd_gantry">
  <!-- An arm of our own for tests: a prismatic rail, an oblique axis (0 0.6 0.8), a negative
       continuous axis, two wrist axes 0.1 rad from parallel, a fixed mount joint with a
       rotation and a tool with rpy. -->
  <link name="world"/>
  <link name="carriage"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l4"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="mount"/>
  <link name="l5"><inertial><mass value="0.5"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="rail" type="prismatic">
    <parent link="world"/><child link="carriage"/>
    <origin xyz="0.2 -0.1 0.05" rpy="0 0 0.4"/>
    <axis xyz="1 0 0"/><limit lower="-0.4" upper="0.4" effort="100" velocity="1"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="carriage"/><child link="l1"/>
    <origin xyz="0.05 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.8" upper="2.8" effort="10" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.06 0.12" rpy="0.05 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.6" upper="1.6" effort="10" velocity="2"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.35 0 0.02" rpy="0 0.1 0"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-2.0" upper="2.0" effort="10" velocity="2"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.3 0.01 0" rpy="1.5708 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="5" velocity="2"/>
  </joint>
  <joint name="mount_joint" type="fixed">
    <parent link="l4"/><child link="mount"/>
    <origin xyz="0.04 0 0" rpy="0 0.1 0"/>
  </joint>
  <joint name="j5" type="continuous">
    <parent link="mount"/><child link="l5"/>
    <origin xyz="0.06 0 0" rpy="0 1.5708 0"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="l5"/><child link="tool"/>
    <origin xyz="0 0.02 0.1" rpy="0.3 -0.2 0.1"/>
  </joint>
</robot>

<?xml version="1.0" ?>
<!-- Test fixture of adaptkin: a 3-joint arm with a mimic gripper. It holds the tags that a
     calibrated-URDF export must keep: <mimic>, <transmission>, <gazebo>, <calibration>,
     <safety_controller>, package:// mesh URIs (Panda meshes of example-robot-data), comments.
     A commented-out joint that the exporter must not take for a real one:
     <joint name="ghost" type="revolute"><origin xyz="9 9 9"/></joint> -->
<robot name="test_mimic_gripper">
  <link name="base_link">
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link0.stl"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link0.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link1.stl"/>
      </geometry>
    </visual>
  </link>
  <link name="link2">
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link2.stl"/>
      </geometry>
    </visual>
  </link>
  <link name="link3">
    <visual>
      <geometry>
        <box size="0.05 0.05 0.2"/>
      </geometry>
    </visual>
  </link>
  <link name="tool"/>
  <link name="left_finger">
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/finger.dae"/>
      </geometry>
    </visual>
  </link>
  <link name="right_finger">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
      <geometry>
        <mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/finger.stl"/>
      </geometry>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
    <calibration rising="0.0"/>
    <dynamics damping="0.1" friction="0.0"/>
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8" soft_upper_limit="2.8"/>
  </joint>
  <!-- joint2 has single quotes and an origin without xyz -->
  <joint name='joint2' type='revolute'>
    <origin rpy='-1.5707963267948966 0 0' />
    <parent link='link1'/>
    <child link='link2'/>
    <axis xyz='0 0 1'/>
    <limit lower='-1.76' upper='1.76' effort='87' velocity='2.175'/>
  </joint>
  <!-- joint3 has no origin at all -->
  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0.0 0.0 0.2" rpy="0 0 -0.7853981633974483"/>
    <parent link="link3"/>
    <child link="tool"/>
  </joint>
  <joint name="finger_joint1" type="prismatic">
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <parent link="tool"/>
    <child link="left_finger"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="finger_joint2" type="prismatic">
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <parent link="tool"/>
    <child link="right_finger"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="20" velocity="0.2"/>
    <mimic joint="finger_joint1" multiplier="1" offset="0"/>
  </joint>

  <transmission name="joint1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="joint1_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>

  <gazebo reference="link1">
    <material>Gazebo/Grey</material>
  </gazebo>
  <gazebo>
    <plugin filename="libgazebo_ros_control.so" name="ros_control">
      <robotNamespace>/test_mimic_gripper</robotNamespace>
    </plugin>
  </gazebo>
</robot>

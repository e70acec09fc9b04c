<?xml version="1.0"?>
<!-- Test robot for hik's kinematics conformance: every joint type hik models, general axes,
     non-trivial rpy origins, a branch, a mimic joint with multiplier and offset, a mimic tag on a
     fixed joint (to be ignored), and the URDF elements real files carry (gazebo, transmission,
     package:// meshes). Written for hik; reference data in kin_mixed_joints.json (Pinocchio). -->
<robot name="mixed_joints">
  <gazebo reference="base"><material>Gazebo/Grey</material></gazebo>
  <link name="base">
    <visual><geometry><mesh filename="package://mixed/meshes/base.stl"/></geometry></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.1" length="0.1"/></geometry></collision>
  </link>
  <joint name="yaw" type="continuous">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0.01 -0.02 0.15" rpy="0.1 -0.2 0.3"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="2"/>
  </joint>
  <link name="l1"/>
  <joint name="slide" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.05 0.1" rpy="0 0.4 0"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <link name="l2"/>
  <joint name="tilt" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.2 0 0" rpy="1.2 0 -0.7"/>
    <axis xyz="1 1 1"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/>
  </joint>
  <link name="l3"/>
  <joint name="flip" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/>
  </joint>
  <link name="l4"/>
  <joint name="tool_fixed" type="fixed">
    <parent link="l4"/><child link="tool"/>
    <origin xyz="0.05 0.05 0.1" rpy="0.3 0.2 0.1"/>
    <mimic joint="flip" multiplier="2"/>
  </joint>
  <link name="tool"/>
  <joint name="finger_a" type="revolute">
    <parent link="tool"/><child link="fa"/>
    <origin xyz="0 0.02 0.03" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/>
  </joint>
  <link name="fa"/>
  <joint name="finger_b" type="revolute">
    <parent link="tool"/><child link="fb"/>
    <origin xyz="0 -0.02 0.03" rpy="0 0 3.14159"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
    <mimic joint="finger_a" multiplier="-1.5" offset="0.1"/>
  </joint>
  <link name="fb"/>
  <joint name="side" type="revolute">
    <parent link="l2"/><child link="side_link"/>
    <origin xyz="0 0.1 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="side_link"/>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="yaw"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>

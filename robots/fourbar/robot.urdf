<?xml version="1.0"?>
<!-- Planar four-bar linkage in the x-y plane, gravity along -y. Spanning tree: the crank
     (actuated, at O1 = (0, 0)) carries the coupler; the rocker hangs from O2 = (1, 0).
     The loop is closed in system.yaml (coupler_end = rocker_end). Links are homogeneous
     rods along their local x axes; inertias about the centres of mass. -->
<robot name="fourbar">
  <material name="grey"><color rgba="0.5 0.5 0.55 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <link name="ground"/>
  <link name="crank">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.01333" iyz="0" izz="0.01333"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.02" length="0.4"/></geometry><material name="blue"/></visual>
  </link>
  <joint name="crank" type="revolute">
    <parent link="ground"/><child link="crank"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="20"/>
  </joint>
  <link name="coupler">
    <inertial><origin xyz="0.5 0 0"/><mass value="2.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.16667" iyz="0" izz="0.16667"/></inertial>
    <visual><origin xyz="0.5 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.02" length="1.0"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank"/><child link="coupler"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="0" velocity="20"/>
  </joint>
  <link name="coupler_end"/>
  <joint name="coupler_end_fixed" type="fixed"><parent link="coupler"/><child link="coupler_end"/><origin xyz="1.0 0 0"/></joint>
  <link name="coupler_point"/>
  <joint name="coupler_point_fixed" type="fixed"><parent link="coupler"/><child link="coupler_point"/><origin xyz="0.5 0.2 0"/></joint>
  <link name="rocker">
    <inertial><origin xyz="0.4 0 0"/><mass value="1.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
    <visual><origin xyz="0.4 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.02" length="0.8"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="rocker" type="revolute">
    <parent link="ground"/><child link="rocker"/><origin xyz="1.0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="0" velocity="20"/>
  </joint>
  <link name="rocker_end"/>
  <joint name="rocker_end_fixed" type="fixed"><parent link="rocker"/><child link="rocker_end"/><origin xyz="0.8 0 0"/></joint>
</robot>

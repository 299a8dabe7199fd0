<?xml version="1.0"?>
<!--
  SIGMA planar Cartesian robot of the paper's Section 5 (eq. 5.1), with a carriage of 1 g (tests only).

  MuJoCo's compiler refuses a moving body without mass, and robots/sigma/sigma.urdf's carriage has
  none; here it has 1 g, so M(q) = diag(1.001, 1) kg instead of I. The tests of the force loop run
  this robot in both engines (tests/test_controllers.py).

  Two prismatic joints move the tool in the horizontal x-y plane; gravity acts
  along -z and so enters no joint.  The x carriage carries the y slide, so the
  x joint moves the mass of both links and the y joint only the slide's: with
  the carriage massless and the slide of unit mass, M(q) = I and F(q, qd) = 0
  exactly, as in (5.1).  The rotational inertias never enter (nothing rotates),
  they are only set so that the model is physical.
-->
<robot name="sigma">
  <link name="base"/>
  <link name="carriage_x">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="slide_y">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base"/>
    <child link="carriage_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="1.0" velocity="10.0"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="carriage_x"/>
    <child link="slide_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-10" upper="10" effort="1.0" velocity="10.0"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="slide_y"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>

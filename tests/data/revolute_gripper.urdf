<?xml version="1.0"?>
<!-- A two-finger gripper whose fingers turn about hinges (tests/test_urdf.py works out its arcs
     by hand). Base link "palm" below the origin; each finger a 10 x 20 x 100 mm bar standing
     on its hinge at x = +-0.05 (axis y), with a 4 x 20 x 30 mm tip block on its inner side:
     the tip's inner face (20 x 30 mm, at 9 mm from the bar's centre line, z from 0.07 to 0.1
     in the finger's link frame) is the pad. The right hinge mimics the left with
     multiplier -1; the left opens at +0.3 rad and closes towards -0.6 rad. Fixed to the left
     finger: "marker", a 6 mm cube 110 mm up its bar (a link the joint moves that is no
     finger), and "knob", a ball inside the bar (no flat face). "ball" hangs below the palm
     on a joint that is neither actuated nor a mimic (held still). -->
<robot name="hinged">
  <link name="palm">
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.1 0.04 0.02"/></geometry>
    </collision>
  </link>
  <link name="left">
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.01 0.02 0.1"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.007 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.004 0.02 0.03"/></geometry>
    </collision>
  </link>
  <link name="right">
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.01 0.02 0.1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.007 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.004 0.02 0.03"/></geometry>
    </collision>
  </link>
  <link name="ball">
    <collision>
      <geometry><sphere radius="0.005"/></geometry>
    </collision>
  </link>
  <joint name="hinge_left" type="revolute">
    <parent link="palm"/>
    <child link="left"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" lower="-0.6" upper="0.3" velocity="1"/>
  </joint>
  <joint name="hinge_right" type="revolute">
    <parent link="palm"/>
    <child link="right"/>
    <origin xyz="-0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" lower="-0.3" upper="0.6" velocity="1"/>
    <mimic joint="hinge_left" multiplier="-1" offset="0"/>
  </joint>
  <joint name="ball_joint" type="prismatic">
    <parent link="palm"/>
    <child link="ball"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="10" lower="0" upper="0.01" velocity="1"/>
  </joint>
  <link name="marker">
    <collision>
      <geometry><box size="0.006 0.006 0.006"/></geometry>
    </collision>
  </link>
  <joint name="marker_joint" type="fixed">
    <parent link="left"/>
    <child link="marker"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
  </joint>
  <link name="knob">
    <collision>
      <geometry><sphere radius="0.004"/></geometry>
    </collision>
  </link>
  <joint name="knob_joint" type="fixed">
    <parent link="left"/>
    <child link="knob"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="mount" type="fixed">
    <parent link="palm"/>
    <child link="mount_plate"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="mount_plate"/>
</robot>

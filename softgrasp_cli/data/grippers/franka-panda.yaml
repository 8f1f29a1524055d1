# The Franka Emika hand (the Panda's gripper), from its own description (franka_description,
# Apache-2.0: ../franka/LICENSE and ../franka/NOTICE.md).
#
# Gripper frame: the one grasp data sets and planners use for this hand (ACRONYM,
# Contact-GraspNet): origin at the hand's base (panda_hand's origin), +z the approach
# direction, the fingers closing along x; it is panda_hand turned 90 degrees about z
# (x = panda_hand's y, y = panda_hand's -x). A candidate's `width` (m) is the distance between
# the two rubber tips' inner faces, up to 80 mm; their centres are 0.10365 m ahead of the
# base (the tool centre point is at 0.1034 m).
#
# Each finger is ../franka/finger.obj (made by meshes/grippers/make_franka.py in the source
# tree): the finger link's four URDF collision boxes in the finger frame, origin at the
# centre of the rubber tip's inner face, the pad (17.5 x 18.5 mm, found by clustering), +z
# the pressing direction, +x (t1, 17.5 mm) along the gripper's y, +y (18.5 mm) along the
# approach. The palm is the hand body's collision mesh. The palm and every finger part are
# checked for collision with the object.
version: 1
name: franka-panda
description: Franka Emika hand (Panda gripper), two 17.5 x 18.5 mm rubber tips, opening up to 80 mm.
units: m
max_width: 0.08
palm:
  mesh: ../franka/hand_collision.stl
  quaternion: [0.7071067811865476, 0.0, 0.0, -0.7071067811865476]   # panda_hand's y onto x
fingers:
  - name: left                 # panda_leftfinger, at +x
    mesh: ../franka/finger.obj
    closing: [-1.0, 0.0, 0.0]
    pad_axis: [0.0, -1.0, 0.0]
    offset: [0.0, 0.0, 0.10365]
  - name: right                # panda_rightfinger, at -x
    mesh: ../franka/finger.obj
    closing: [1.0, 0.0, 0.0]
    pad_axis: [0.0, 1.0, 0.0]
    offset: [0.0, 0.0, 0.10365]

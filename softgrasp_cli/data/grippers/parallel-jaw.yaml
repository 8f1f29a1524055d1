# A two-finger parallel-jaw gripper with flat rubber pads.
#
# Gripper frame: origin where the two pad centres meet when closed (width 0); +x the
# closing axis (the left finger presses along +x, the right along -x); +z the approach
# direction, from the palm towards the object. A candidate's pose maps this frame into the
# object frame; its `width` (m) is the distance between the two pad faces when open.
#
# Each finger is `../fingers/flat_pad_finger.stl` (made by meshes/fingers/make_fingers.py
# in the source tree): a 22 x 45 x 12 mm block whose pad face is flat over 18 x 40 mm
# (chamfered edges), found by clustering the link mesh. In the finger frame the pad centre
# is the origin and +z the pressing direction; +x (the pad's t1, 18 mm) maps to `pad_axis`
# and +y (40 mm) to `closing x pad_axis`, here +z: the pads are long along the approach
# direction. The palm (30 x 120 x 40 mm box) stands 5 mm behind the fingers' ends; it and
# the links are checked for collision with the object.
version: 1
name: parallel-jaw
description: Parallel-jaw gripper, two flat 18 x 40 mm rubber pads, opening up to 90 mm.
units: mm                      # of the mesh files only; every number below is in metres
max_width: 0.09
palm:
  mesh: ../fingers/palm.stl
  position: [0.0, 0.0, -0.0275]
  quaternion: [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]   # palm's closing axis (y) onto x
fingers:
  - name: left
    mesh: ../fingers/flat_pad_finger.stl
    closing: [1.0, 0.0, 0.0]
    pad_axis: [0.0, 1.0, 0.0]
  - name: right
    mesh: ../fingers/flat_pad_finger.stl
    closing: [-1.0, 0.0, 0.0]
    pad_axis: [0.0, -1.0, 0.0]

# A three-finger gripper with small round fingertip pads, closing radially.
#
# Gripper frame: origin on the axis where the fingertips meet (width 0); +z the approach
# direction. The fingers stand at 0, 120 and 240 degrees about +z and press towards the
# axis; at opening `width` (m) each pad face is width / 2 from the axis.
#
# Each finger is `../fingers/round_tip_finger.stl` (made by meshes/fingers/make_fingers.py
# in the source tree): a cylinder of radius 8 mm whose tip is flat over a disc of radius 6
# mm (a 64-gon, found by clustering the link mesh) with a 45-degree chamfer ring; the
# finger points along its pressing direction. The pad is round, so `pad_axis` only fixes
# the frame; here +z. No palm is modelled; the links are checked for collision with the
# object.
version: 1
name: fingertip
description: Three-finger gripper, round 6 mm-radius fingertip pads, closing radially.
units: mm                      # of the mesh files only; every number below is in metres
max_width: 0.12
fingers:
  - name: f0
    mesh: ../fingers/round_tip_finger.stl
    closing: [-1.0, 0.0, 0.0]
    pad_axis: [0.0, 0.0, 1.0]
  - name: f120
    mesh: ../fingers/round_tip_finger.stl
    closing: [0.5, -0.8660254037844386, 0.0]
    pad_axis: [0.0, 0.0, 1.0]
  - name: f240
    mesh: ../fingers/round_tip_finger.stl
    closing: [0.5, 0.8660254037844386, 0.0]
    pad_axis: [0.0, 0.0, 1.0]

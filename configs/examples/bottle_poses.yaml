# Pose candidates for the bundled parallel-jaw gripper on the YCB bleach-cleanser bottle.
#
# Object frame = mesh frame: z up the bottle (0 to 0.25 m), the bottle's wide side along x
# (about -0.064 to 0.029 m at mid height) and its thin side along y (about -0.017 to
# 0.040 m); centre of mass (volume centroid) about (-0.017, 0.012, 0.100).
#
# Gripper frame (docs/input.md, "Bundled grippers"): +x the closing axis, +z the approach
# direction (palm -> object); the pads are 18 x 40 mm, long along the approach, and the
# palm's front face is 27.5 mm behind the pad centres. A pose maps the gripper frame into
# the object frame (position + quaternion w, x, y, z, or a 4x4 matrix); `width` is the
# opening the pads close from (at most 0.09 m). Every grasp below closes across the
# bottle's thin side (gripper x onto object y). All numbers in metres.
version: 1
object:
  mesh: ../../meshes/objects/ycb_021_bleach_cleanser.ply
  units: m
  mass: 0.5                  # kg: m g = 4.905 N
gripper: parallel-jaw
contact:
  mu: 0.8
  f_max: 15.0                # N
  h_max: 0.001               # m
  stiffness: 2.0e7           # N/m^3: forces are reported
gravity: 9.81
candidates:
  # Approach along -x from the bottle's +x end, at the height of the centre of mass; the
  # pads reach over x in [-0.015, 0.025]; the palm's front face (x = 0.0325) stays 3 mm
  # clear of the bottle's end (x up to 0.0295 there).
  - id: back-mid
    pose: {position: [0.005, 0.0118, 0.10], quaternion: [0.5, -0.5, -0.5, 0.5]}
    width: 0.085
  # The same approach 2 cm higher and 4.5 mm further out: smaller patches, further from
  # the centre of mass.
  - id: back-high
    pose: {position: [0.0095, 0.0118, 0.12], quaternion: [0.5, -0.5, -0.5, 0.5]}
    width: 0.085
  # Approach along +x from the bottle's -x end, given as a 4x4 matrix (grasp2obj, rows):
  # gripper x -> object y, y -> z, z (approach) -> x. Pads over x in [-0.064, -0.024].
  - id: front-mid-matrix
    pose:
      matrix:
        - [0.0, 0.0, 1.0, -0.044]
        - [1.0, 0.0, 0.0, 0.0118]
        - [0.0, 1.0, 0.0, 0.10]
        - [0.0, 0.0, 0.0, 1.0]
    width: 0.08
  # As front-mid, the approach turned 20 degrees about the closing axis (pointing
  # slightly upwards): the pads lie tilted on the bottle's sides.
  - id: front-tilted
    pose: {position: [-0.046, 0.0118, 0.10],
           quaternion: [0.5792279653395692, 0.40557978767263886, 0.40557978767263886,
                        0.5792279653395691]}
    width: 0.085
  # From above, at the shoulder under the cap: the pads cover z in [0.21, 0.25], the
  # palm's front face is at z = 0.2575, above the cap. Small patches: ok but unstable.
  - id: top-shoulder
    pose: {position: [-0.01, 0.0118, 0.23], quaternion: [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]}
    width: 0.06
  # collision: as back-mid, 5 mm deeper; the palm's front face (x = 0.0275) is inside the
  # bottle's end (x up to 0.0295).
  - id: back-too-deep
    pose: {position: [0.0, 0.0118, 0.10], quaternion: [0.5, -0.5, -0.5, 0.5]}
    width: 0.085
  # no_contact: from above, 5 cm over the cap; the fingers close fully on nothing.
  - id: above-cap
    pose: {position: [-0.01, 0.0118, 0.30], quaternion: [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]}
    width: 0.06

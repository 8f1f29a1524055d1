# A bleach-cleanser bottle (YCB 021, a 16k-face scan) held by two soft pads.
# Object frame = mesh frame: z up the bottle (0 to 0.25 m), the bottle's thin side along y.
# Centre of mass (volume centroid) about (-0.017, 0.012, 0.100). Points lie on the surface,
# normals point from each pad into the object; all numbers in metres.
version: 1
object:
  mesh: ../../meshes/objects/ycb_021_bleach_cleanser.ply
  units: m
  mass: 0.5                  # kg
gripper:
  pad: {rectangle: [0.02, 0.03]}   # sizes along t1 and t2
contact:
  mu: 0.8
  f_max: 15.0                # N
  h_max: 0.001               # m
  stiffness: 2.0e7           # N/m^3: forces are reported
  press: depth
  gws: linf
gravity: 9.81
candidates:
  - id: mid-y                # across the thin side, at the height of the centre of mass
    contacts:
      - {point: [-0.017, -0.0167, 0.10], normal: [0, 1, 0]}
      - {point: [-0.017, 0.0396, 0.10], normal: [0, -1, 0]}
  - id: low-y                # 3 cm below the centre of mass
    contacts:
      - {point: [-0.017, -0.0184, 0.07], normal: [0, 1, 0]}
      - {point: [-0.017, 0.0414, 0.07], normal: [0, -1, 0]}
  - id: high-y               # 3 cm above
    contacts:
      - {point: [-0.017, -0.0147, 0.13], normal: [0, 1, 0]}
      - {point: [-0.017, 0.0378, 0.13], normal: [0, -1, 0]}
  - id: mid-x                # across the wide side (9.3 cm), pads turned upright
    contacts:
      - {point: [-0.0636, 0.012, 0.10], normal: [1, 0, 0], pad_axis: [0, 0, 1]}
      - {point: [0.0294, 0.012, 0.10], normal: [-1, 0, 0], pad_axis: [0, 0, 1]}
  - id: off-centre-y         # 1.8 cm off the centre of mass along x, pads upright
    contacts:
      - {point: [-0.035, -0.0154, 0.11], normal: [0, 1, 0], pad_axis: [0, 0, 1]}
      - {point: [-0.035, 0.039, 0.11], normal: [0, -1, 0], pad_axis: [0, 0, 1]}
  - id: round-pads-y         # the contacts' own round pads, radius 8 mm
    contacts:
      - {point: [-0.017, -0.0173, 0.09], normal: [0, 1, 0], pad: {circle: 0.008}}
      - {point: [-0.017, 0.0402, 0.09], normal: [0, -1, 0], pad: {circle: 0.008}}

# A YCB master chef can (002, a 16k-face scan, closed) held by three and four soft pads at
# equal angles around its axis (z up, 0 to 0.14 m); the centre of mass is the volume centroid,
# about (-0.0171, -0.0098, 0.0706). Points lie on the surface, normals point from each pad into
# the object; all numbers in metres.
version: 1
object:
  mesh: ../../meshes/objects/ycb_002_master_chef_can.ply
  units: m
  mass: 0.414                # kg (the full can)
gripper:
  pad: {rectangle: [0.02, 0.02]}
contact:
  mu: 0.8
  f_max: 15.0                # N
  h_max: 0.001               # m
  stiffness: 2.0e7           # N/m^3: forces are reported
  press: depth
  gws: linf
gravity: 9.81
candidates:
  - id: three-mid            # three pads 120 deg apart at the height of the centre of mass
    contacts:
      - {point: [-0.0171, 0.0400, 0.0706], normal: [0.0000, -1.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0599, -0.0345, 0.0706], normal: [0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [0.0260, -0.0346, 0.0706], normal: [-0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}
  - id: three-low            # the same, 3 cm lower
    contacts:
      - {point: [-0.0171, 0.0403, 0.0406], normal: [0.0000, -1.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0603, -0.0347, 0.0406], normal: [0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [0.0262, -0.0348, 0.0406], normal: [-0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}
  - id: three-turned         # three pads turned 90 deg about the axis
    contacts:
      - {point: [0.0325, -0.0098, 0.0706], normal: [-1.0000, 0.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0420, 0.0334, 0.0706], normal: [0.5000, -0.8660, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0418, -0.0526, 0.0706], normal: [0.5000, 0.8660, 0.0000], pad_axis: [0, 0, 1]}
  - id: four-mid             # four pads 90 deg apart
    contacts:
      - {point: [0.0325, -0.0098, 0.0706], normal: [-1.0000, 0.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0171, 0.0400, 0.0706], normal: [0.0000, -1.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0667, -0.0098, 0.0706], normal: [1.0000, 0.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0171, -0.0594, 0.0706], normal: [0.0000, 1.0000, 0.0000], pad_axis: [0, 0, 1]}
  - id: three-down           # three pads, gravity known: straight down
    gravity_direction: [0, 0, -1]
    contacts:
      - {point: [-0.0171, 0.0400, 0.0706], normal: [0.0000, -1.0000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [-0.0599, -0.0345, 0.0706], normal: [0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}
      - {point: [0.0260, -0.0346, 0.0706], normal: [-0.8660, 0.5000, 0.0000], pad_axis: [0, 0, 1]}

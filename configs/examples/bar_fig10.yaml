# The paper's Fig. 10: a rectangular bar of uniform mass (0.3 x 0.04 x 0.04 m, 0.5 kg, so
# m g = 4.9 N with g = 9.8) grasped by two opposed pads at growing distance from its centre
# of mass (the origin). As in the paper, e_n is fixed at 0.1 m for every finger
# (contact.e_n overrides the value from the contact patch); Q falls as the grasp moves out.
version: 1
object:
  mesh: ../../meshes/objects/bar_300x40x40mm.stl
  units: m
  mass: 0.5                  # kg
gripper:
  pad: {rectangle: [0.02, 0.02]}
contact:
  mu: 0.8
  f_max: 15.0                # N
  h_max: 0.001               # m
  e_n: 0.1                   # m, fixed as in the paper's Fig. 10
gravity: 9.8
candidates:
  - id: d000mm
    contacts:
      - {point: [0.00, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.00, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d020mm
    contacts:
      - {point: [0.02, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.02, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d040mm
    contacts:
      - {point: [0.04, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.04, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d060mm
    contacts:
      - {point: [0.06, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.06, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d080mm
    contacts:
      - {point: [0.08, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.08, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d100mm
    contacts:
      - {point: [0.10, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.10, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d120mm
    contacts:
      - {point: [0.12, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.12, -0.05, 0.0], normal: [0, 1, 0]}
  - id: d140mm
    contacts:
      - {point: [0.14, 0.05, 0.0], normal: [0, -1, 0]}
      - {point: [0.14, -0.05, 0.0], normal: [0, 1, 0]}

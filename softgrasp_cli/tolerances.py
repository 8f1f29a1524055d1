"""Named tolerances, each with the reason for its value."""

#: A face faces the pad when ``m . n < -FACING``: side walls exactly perpendicular to the pad
#: (axis-aligned boxes) project to zero area and must not be clipped at all.
FACING = 1e-9

#: Slack on the length of unit vectors given in input files (normals, quaternions); they are
#: normalised within it. Four printed digits (0.7071, 0.7071, 0) are accepted; a vector
#: further off is a mistake and rejected.
UNIT = 1e-4

"""Named tolerances, each with the reason for its value."""

#: A face faces the pad when ``m . n < -FACING``: side walls exactly perpendicular to the pad
#: (axis-aligned boxes) project to zero area and must not be clipped at all.
FACING = 1e-9

#: Relative slack on unit vectors given in input files (normals, quaternions): YAML with six
#: printed digits is still accepted, anything further off is a mistake.
UNIT = 1e-6

#: Vertices closer than this (metres) are merged when a mesh is prepared; below any scanner's
#: resolution, above float64 noise on coordinates of order 1 m.
MERGE = 1e-10

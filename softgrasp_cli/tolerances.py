"""Named tolerances, each with the reason for its value."""

#: Floor of a divisor or a length: keeps an exact zero from dividing (any tiny positive
#: number works; this one is below every length and force softgrasp meets).
TINY = 1e-300

#: A face faces the pad when ``m . n < -FACING``: side walls exactly perpendicular to the pad
#: (axis-aligned boxes) project to zero area and must not be clipped at all.
FACING = 1e-9

#: Slack on the length of unit vectors given in input files (normals, quaternions); they are
#: normalised within it. Four printed digits (0.7071, 0.7071, 0) are accepted; a vector
#: further off is a mistake and rejected.
UNIT = 1e-4

#: Holding forces (quality.holding) are returned only when their net wrench balances the
#: weight to this fraction of it (moments over the grasp size): a force command this close
#: is as good as exact for a gripper, and the solver's solutions reach ~1e-12.
HOLD_EQUILIBRIUM = 1e-6

#: A ``pad_axis`` (or ``t1``) is parallel to the normal when the sine of their angle is below
#: this: its part orthogonal to the normal would carry too few digits to fix ``t1``. A
#: finger's ``pad_axis`` is orthogonal to its closing direction when their cosine is below it.
PARALLEL = 1e-6

#: Largest ``|R^T R - I|`` entry and ``|det R - 1|`` of a pose matrix in an input file, and
#: largest deviation of its last row from ``0 0 0 1``, taken silently: a matrix printed to 7
#: digits passes. The accepted rounding is removed (nearest rotation).
ROTATION = 1e-6

#: Beyond ``ROTATION`` and up to this, a pose matrix's rotation is projected to the nearest
#: rotation with a warning in its candidate's record: a matrix printed to 4 decimals (as
#: planners often write them, off by ~1e-4) is meant as a rotation; a scaled or sheared one
#: (off by 1e-2 and more) is a mistake and rejected.
ROTATION_PROJECT = 1e-3

#: Grasp quality: a support value (or q) below this fraction of f_max is reported as exactly
#: zero (no zero-moment force resists gravity in that direction); rounding of the dual.
ZERO_FORCE = 1e-12

#: m a physics-engine check (``softgrasp simulate``) lets the object's centre of mass move
#: and still call it held: twice the most a pad's servo gives way (``simulate.rig.
#: SERVO_TRAVEL``; the bundled examples sag 0.001-0.4 mm at 0.9 of their limit) and far
#: below a slip's travel in the hold time (decimetres to metres at 1.1 of it).
SIM_HELD = 1e-3

#: Settled contact (contact.settle) ends where the net pressure wrench is this fraction of the
#: squeeze (the sum of the pads' forces; moments over the grasp's size): far below what a
#: change of Q by its own tolerance needs, and well above the rounding of the integrals.
SETTLE_RESIDUAL = 1e-9

#: Largest rotation (rad, 30 degrees) of a settling object: beyond it the small motion the
#: pads' soft layers take up has become the object turning out of the hand (would_twist_out).
SETTLE_ROTATION = 0.5235987755982988

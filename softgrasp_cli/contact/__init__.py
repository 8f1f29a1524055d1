"""Contact geometry, in the order a pad meets the object (docs/CONVENTIONS.md).

``mesh`` (prepared meshes; ``adjacency``, ``collision``), ``pads`` (flat pad areas and
clipping by them; ``polygon``), ``placement`` (first touch), ``patch`` (pressing, visibility
with ``occlusion``, exact integrals with ``integrate``: the :class:`~.patch.Patch`), and
``gripper`` (fingers placing the pads).
"""

"""Contact geometry: mesh, adjacency, collision, pads, placement, patch."""

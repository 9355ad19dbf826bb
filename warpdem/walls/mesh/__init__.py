"""walls.mesh."""

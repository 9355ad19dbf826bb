"""shapes.superquadric."""

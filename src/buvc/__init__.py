"""buvc: safe multi-robot coverage control with buffered uncertain Voronoi cells."""

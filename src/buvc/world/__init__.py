"""The world: region and obstacles, density, robots, boundary walls and localisation error."""

__all__: list[str] = []

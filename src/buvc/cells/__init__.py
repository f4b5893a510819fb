"""The convex cells of a team: BUVC half-planes, their clipping and the cut certificate."""

__all__: list[str] = []

"""Experiments over the world and the agents: closed-loop runs by name, campaigns and their
reports, run directories."""

__all__: list[str] = []

"""The simulated world: the field plant composed with its instruments, pump, weather and
fault injection, the scenarios as data, and the closed-loop runner. Agents never import it."""

__all__: list[str] = []

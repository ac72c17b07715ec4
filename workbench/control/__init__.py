"""Controllers: every one maps (observation, reference) to a flow per loop through ``step``."""

__all__: list[str] = []

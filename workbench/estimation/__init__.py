"""State and weight estimation: sigma points, the UKF, and the dual UKF of the paper."""

__all__: list[str] = []

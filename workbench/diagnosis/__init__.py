"""Fault diagnosis: residuals, detectors, isolation, and the supervisor that accommodates."""

__all__: list[str] = []

"""The neural state-space plant model (paper eq. 7): module, stability, data, training, checkpoints."""

__all__: list[str] = []

"""Generated data sets: identification days, labelled fault sets, and the random days and
faults they are drawn from."""

__all__: list[str] = []

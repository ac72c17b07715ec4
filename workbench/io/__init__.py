"""Input and output: MCAP logs, tables, figures, manifests, checkpoint files, atomic writes."""

__all__: list[str] = []

"""Analysis of runs: comparisons, describing functions, reports."""

__all__: list[str] = []

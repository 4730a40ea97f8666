"""Plots (PNG) for people to look at. matplotlib is imported only here and only when a
plot is made, with the Agg backend: no screen needed, and nothing else pays for it."""
from __future__ import annotations


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt

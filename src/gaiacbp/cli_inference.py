"""``gaiacbp mock``, ``fit`` and ``prior-predictive`` (registered by :mod:`gaiacbp.cli`)."""


def add_commands(sub) -> None:
    """Register the inference commands (none yet)."""

"""The one check every config section's ``__post_init__`` uses."""


def check(ok: bool, message: str) -> None:
    """Raise ``ValueError(message)`` unless ``ok`` (``from_dict`` turns it into a
    ``ConfigError``)."""
    if not ok:
        raise ValueError(message)

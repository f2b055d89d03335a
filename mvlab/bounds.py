"""Checks of a settings dataclass's numeric fields, shared by every layer: each names the class,
the field and the value it was given (``PushSettings.speed_m_s must be > 0, got 0.0``)."""

from __future__ import annotations


def require_positive(settings: object, *names: str) -> None:
    """ValueError unless every named field is > 0 (NaN fails too)."""
    for name in names:
        value = getattr(settings, name)
        if not value > 0:
            raise ValueError(f"{type(settings).__name__}.{name} must be > 0, got {value}")


def require_non_negative(settings: object, *names: str) -> None:
    """ValueError unless every named field is >= 0 (NaN fails too)."""
    for name in names:
        value = getattr(settings, name)
        if not value >= 0:
            raise ValueError(f"{type(settings).__name__}.{name} must be >= 0, got {value}")

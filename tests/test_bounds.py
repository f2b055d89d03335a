"""The shared settings checks: the message names class, field and value; NaN fails."""

import math
from dataclasses import dataclass

import pytest

from mvlab.bounds import require_non_negative, require_positive


@dataclass
class Speeds:
    speed_m_s: float = 0.1
    margin_m: float = 0.0


def test_positive_and_non_negative_fields_are_checked_by_name():
    require_positive(Speeds(), "speed_m_s")
    require_non_negative(Speeds(), "speed_m_s", "margin_m")
    with pytest.raises(ValueError, match=r"^Speeds\.margin_m must be > 0, got 0\.0$"):
        require_positive(Speeds(), "speed_m_s", "margin_m")
    with pytest.raises(ValueError, match=r"^Speeds\.margin_m must be >= 0, got -0\.01$"):
        require_non_negative(Speeds(margin_m=-0.01), "margin_m")
    with pytest.raises(ValueError, match="speed_m_s must be > 0, got nan"):
        require_positive(Speeds(speed_m_s=math.nan), "speed_m_s")

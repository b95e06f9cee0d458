"""detail_words: what a status detail says, without its numbers (planner and monitor)."""
from __future__ import annotations

from apf_common.status_text import detail_words


def test_numbers_do_not_count_words_do() -> None:
    a = detail_words('looking before moving: unobserved floor at bearing -37° (odom)')
    assert a == detail_words('looking before moving: unobserved floor at bearing 30.5° (odom)')
    assert a != detail_words('moving')
    assert detail_words('turned 40° of 360°') == 'turned #° of #°'
    assert detail_words('target reached (0.395 m from its centre)') != \
        detail_words('target reached')
    assert detail_words('') == ''

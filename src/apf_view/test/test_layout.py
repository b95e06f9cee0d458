from __future__ import annotations

import json
import re
from pathlib import Path

from apf_view.layout import layout_json
from apf_view.topics import DEFAULT_TOPICS, parse_topics

SHIPPED = Path(__file__).resolve().parents[1] / 'foxglove' / 'apf_view_layout.json'


def test_shipped_layout_is_the_generated_one() -> None:
    assert SHIPPED.read_text() == layout_json(), (
        'regenerate: python -m apf_view.layout > src/apf_view/foxglove/apf_view_layout.json')


def test_layout_uses_only_topics_the_bridge_serves() -> None:
    served = {'/' + s.name.lstrip('/') for s in parse_topics(DEFAULT_TOPICS)}
    text = SHIPPED.read_text()
    used = {m.split('.')[0] for m in re.findall(r'"(/[a-z_/]+(?:\.[a-z_.]+)?)"', text)}
    assert used and used <= served, used - served
    panels = re.findall(r'"panelType": "(\w+)"', text)
    assert {'Image', 'ThreeDee', 'Plot', 'StateTransitions', 'RawMessages'} <= set(panels)
    json.loads(text)

"""TOML written by shoal (``design --fit``) reads back as the same values, whatever the text.

A scenario's name may hold any character TOML can escape (``"a\\u0007b"`` is a valid name):
the written file must escape it again, in values, keys and the header's comments (TOML
forbids raw control characters and DEL in all three).
"""

import tomllib

from hypothesis import given, settings
from hypothesis import strategies as st

from shoal.toml_text import dumps

TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=30)


@settings(max_examples=300, deadline=None)
@given(name=TEXT, key=TEXT.filter(bool), header=TEXT)
def test_any_text_reads_back_as_written(name, key, header):
    data = {"name": name, "formation": {"parameters": {key: 1.5}}, "labels": [name, key]}
    text = dumps(data, header=f"fitted from {name}\n{header}")
    assert tomllib.loads(text) == data


def test_control_characters_and_del_are_escaped_not_written():
    text = dumps({"name": "a\x07b\x7fc\x1b[31m"}, header="from a\x07b\x7f")
    assert not any((ord(c) < 32 and c != "\n") or ord(c) == 127 for c in text), repr(text)
    assert tomllib.loads(text)["name"] == "a\x07b\x7fc\x1b[31m"

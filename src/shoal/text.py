"""Text that came from a user's file, made safe to show.

A scenario's name, a TOML key or a path is shown on a terminal (through rich, which reads
``[bold]`` as markup) and in figure titles (through matplotlib, which reads ``$...$`` as
mathtext). :func:`plain` makes such text inert: control characters (an ESC byte would
reach the terminal and drive it) are written as escapes; :func:`for_terminal` also escapes
rich markup, :func:`for_figure` matplotlib's mathtext.
"""

from __future__ import annotations

import re

from rich.markup import escape

# C0 controls but tab and newline, DEL, C1 controls, and the bidirectional overrides
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def plain(text: object) -> str:
    r"""``str(text)`` with every control character written as an escape.

    Parameters
    ----------
    text : object
        Anything printable (a scenario's name, a key).

    Examples
    --------
    >>> plain("a\x1b[31mb")
    'a\\x1b[31mb'
    """
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), str(text))


def for_terminal(text: object) -> str:
    """:func:`plain`, with rich markup escaped (``[bold]`` is shown, not applied).

    Parameters
    ----------
    text : object
        Anything printable.
    """
    return escape(plain(text))


def for_figure(text: object) -> str:
    """:func:`plain`, with matplotlib's mathtext dollar signs escaped.

    Parameters
    ----------
    text : object
        Anything printable.
    """
    return plain(text).replace("$", r"\$")

"""Text from scene files made safe for where it is shown: terminals, CSV cells and web pages.

Scene files, mesh files and folder names are other people's text. Three places
would interpret it instead of showing it:

==============  ==============================================  ==========================================
where           what would act                                  what :mod:`compare.text` does
==============  ==============================================  ==========================================
a terminal      C0/C1 control characters (ESC sequences that    :func:`terminal_safe`: each becomes a
                move the cursor, recolour, retitle, clear)      visible ``\\x1b``-style escape
a spreadsheet   a cell starting with ``= + - @`` (or TAB/CR)    :func:`csv_safe`: a leading ``'`` (OWASP's
                is run as a formula                             advice); numbers are left as they are
a web page      bidirectional overrides and isolates that       :func:`page_safe`: each becomes a visible
                reorder what the reader sees; control           ``⟨U+202E⟩`` marker, each control
                characters a page would not show                character a ``\x1b``-style escape
==============  ==============================================  ==========================================

HTML escaping itself is Jinja2's autoescape (:mod:`compare.report`).
"""

from __future__ import annotations

import re

#: Bidirectional formatting characters (Unicode's Bidi_Control property): marks, embeddings,
#: overrides and isolates. Any of them can make text read differently from what it is.
BIDI_CONTROLS = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")

# C0 controls except TAB and LF, DEL, C1 controls, and the bidi controls
_TERMINAL_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f" + "".join(sorted(BIDI_CONTROLS)) + "]")
_BIDI = re.compile("[" + "".join(sorted(BIDI_CONTROLS)) + "]")
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(inf|nan)$", re.IGNORECASE)


def _escape(match: re.Match) -> str:
    code = ord(match.group(0))
    return f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}"


def terminal_safe(text: str) -> str:
    """``text`` with every control character a terminal would act on written as a visible escape.

    TAB and newline are kept (messages span lines); ESC, BEL, CR, backspace,
    DEL, the C1 controls and the bidi controls become ``\\x1b``, ``\\u202e``, …

    >>> terminal_safe("scene\\x1b[31mred")
    'scene\\\\x1b[31mred'
    """
    return _TERMINAL_UNSAFE.sub(_escape, str(text))


def csv_safe(value: object) -> object:
    """A CSV cell that no spreadsheet runs as a formula.

    Strings starting with ``= + - @``, TAB or CR get a leading ``'``, unless
    they are plain numbers (``-0.5`` stays ``-0.5``); other values are
    returned as they are.

    >>> csv_safe("=HYPERLINK(\\"x\\")"), csv_safe("-0.25"), csv_safe(-1.5)
    ('\\'=HYPERLINK("x")', '-0.25', -1.5)
    """
    if isinstance(value, str) and value.startswith(_FORMULA_START) and not _NUMBER.match(value):
        return "'" + value
    return value


def bidi_visible(text: str) -> str:
    """``text`` with every bidirectional control shown as a visible ``⟨U+XXXX⟩`` marker.

    >>> bidi_visible("abc\\u202edef")
    'abc⟨U+202E⟩def'
    """
    return _BIDI.sub(lambda m: f"⟨U+{ord(m.group(0)):04X}⟩", str(text))


_PAGE_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def page_safe(text: str) -> str:
    """``text`` for a web page: bidi controls as visible ``⟨U+XXXX⟩`` markers, control characters escaped.

    HTML escaping is the template engine's job; this makes visible what it
    would pass through unseen or reordering.

    >>> page_safe("a\x1bb\u202ec")
    'a\\\\x1bb⟨U+202E⟩c'
    """
    return _PAGE_UNSAFE.sub(_escape, bidi_visible(text))

"""STATUSTEXT on the wire: a text over 50 characters goes in chunks, and a receiver joins them.

MAVLink 2 gives the chunks of one text a shared non-zero ``id`` and ``chunk_seq`` 0, 1, ...; a
receiver knows the last chunk by its being shorter than 50 characters, so a text that fills its last
chunk exactly ends with an empty one. The bridge splits (``chunks``); the node, the reference client
and the tests' ground station join (``TextJoiner``), as QGroundControl does.
"""

from __future__ import annotations

STATUSTEXT_CHUNK = 50  # characters in one STATUSTEXT's text field
MAX_TEXT = 20 * STATUSTEXT_CHUNK  # a sender that never ends a text is cut here


def chunks(text: str) -> list[bytes]:
    """The text fields to send ``text`` in: one, or its chunks (the last shorter than 50, maybe empty)."""
    raw = text.encode("ascii", "replace")
    if len(raw) <= STATUSTEXT_CHUNK:
        return [raw]
    parts = [raw[i:i + STATUSTEXT_CHUNK] for i in range(0, len(raw), STATUSTEXT_CHUNK)]
    if len(parts[-1]) == STATUSTEXT_CHUNK:
        parts.append(b"")
    return parts


class TextJoiner:
    """Joins received chunks into whole texts."""

    def __init__(self) -> None:
        self._partial: dict[int, str] = {}  # text id -> the text so far

    def add(self, text_id: int, chunk: str) -> str | None:
        """The whole text once ``chunk`` ends one, else None. Trailing whitespace goes: PX4 ends a text
        it also sends as an EVENT with a tab."""
        chunk = chunk.rstrip("\x00")
        if not text_id:
            return chunk.rstrip()
        text = self._partial.pop(text_id, "") + chunk
        if len(chunk) == STATUSTEXT_CHUNK and len(text) < MAX_TEXT:
            self._partial[text_id] = text
            return None
        return text.rstrip()

"""A docs page with a generated part: the block between ``<!-- results -->`` and ``<!-- /results -->``
is replaced, the hand-written text around it is kept."""

from __future__ import annotations

import re
from pathlib import Path

BEGIN, END = "<!-- results -->", "<!-- /results -->"
BLOCK = re.compile(rf"^{re.escape(BEGIN)}$.*?^{re.escape(END)}$", re.M | re.S)
"""the generated part: the markers each alone on a line (a marker quoted in the prose is not one)"""


def write_block(page: Path, block: str, title: str) -> None:
    """Put ``block`` (without the markers) between the markers of ``page`` (each alone on a line); a page without them
    gets a ``## Results`` section at its end, a missing page starts with ``# title``."""
    block = f"{BEGIN}\n{block.strip()}\n{END}"
    text = page.read_text() if page.exists() else f"# {title}\n\n"
    found = BLOCK.search(text)
    if found:
        text = text[:found.start()] + block + text[found.end():]
    else:
        text = text.rstrip() + "\n\n## Results\n\n" + block + "\n"
    page.parent.mkdir(parents=True, exist_ok=True)
    tmp = page.with_name(f".{page.name}.tmp")
    tmp.write_text(text)
    tmp.replace(page)

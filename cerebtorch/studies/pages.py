"""A docs page with a generated part: the block between ``<!-- results -->`` and ``<!-- /results -->``
is replaced, the hand-written text around it is kept."""

from __future__ import annotations

from pathlib import Path

BEGIN, END = "<!-- results -->", "<!-- /results -->"


def write_block(page: Path, block: str, title: str) -> None:
    """Put ``block`` (without the markers) between the markers of ``page``; a page without them
    gets a ``## Results`` section at its end, a missing page starts with ``# title``."""
    block = f"{BEGIN}\n{block.strip()}\n{END}"
    text = page.read_text() if page.exists() else f"# {title}\n\n"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip() + "\n\n## Results\n\n" + block + "\n"
    page.parent.mkdir(parents=True, exist_ok=True)
    tmp = page.with_name(f".{page.name}.tmp")
    tmp.write_text(text)
    tmp.replace(page)

"""What a config is for: its leading comment, the way every shipped config opens (its first
sentence, shown by ``pipealign list`` and results/index.html)."""

from __future__ import annotations

import re
from pathlib import Path


def config_purpose(path: Path, limit: int = 100) -> str:
    """The first sentence of the comment block a config file opens with ('' without one)."""
    comment = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError:
        return ""
    for line in lines:
        if not line.startswith("#"):
            break
        comment.append(line.lstrip("# ").rstrip())
    text = " ".join(" ".join(comment).strip().split("\n\n")[0].split())
    purpose = re.split(r"\.\s+(?=[A-Z(])", text)[0].rstrip(".")
    return purpose if len(purpose) <= limit else purpose[:limit - 1] + "\u2026"

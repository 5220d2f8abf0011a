"""A mkdocs hook: lay the sources out as installed, for mkdocstrings.

setuptools' package-dir maps ``envs/``, ``controllers/`` and ``benchmarks/`` into
``pipealign``; griffe (mkdocstrings' reader) looks for a package's modules inside the package's
own folder. So, before the build, ``build/api-src/pipealign`` is made of links to
``pipealign/``'s files and to the three folders, and mkdocs.yml points griffe there. Nothing is
imported: the API pages are read from the source, as the source is.
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "build" / "api-src" / "pipealign"


def on_startup(command: str, dirty: bool) -> None:
    if LAYOUT.exists():
        shutil.rmtree(LAYOUT)
    LAYOUT.mkdir(parents=True)
    for item in (ROOT / "pipealign").iterdir():
        if item.name != "__pycache__":
            (LAYOUT / item.name).symlink_to(item, target_is_directory=item.is_dir())
    for room in ("envs", "controllers", "benchmarks"):
        (LAYOUT / room).symlink_to(ROOT / room, target_is_directory=True)

"""What the package carries besides its code, found where a checkout has it: the shipped
configs (``configs/``, with the ``parts/`` and ``tuned/`` files they include by relative path)
and the suite's reference (``results/suite/``: its run.json, episodes.csv and committed tables).

``pyproject.toml``'s package data puts them in the wheel at the same paths relative to the
package as in the repository, so one rule finds them installed or not: in a checkout (an
editable install) they are the checkout's own files, installed they are the wheel's copies.
The models (``results/models/``) are not packaged: a config whose learned entry needs them
says which folder is missing and how to get it.
"""

from __future__ import annotations

from pathlib import Path

#: The folder holding ``configs/`` and ``results/``: the checkout, or the installed package.
ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


def config_names() -> list[str]:
    """The packaged configs' names (``quick`` for ``configs/quick.yaml``), sorted."""
    return sorted(p.stem for p in CONFIGS.glob("*.yaml"))


def config_path(config: str | Path) -> Path:
    """The file a config argument means: a path that exists, as given; else the packaged config
    it names, by name (``quick``), file name (``quick.yaml``) or its path in a checkout
    (``configs/quick.yaml``). ValueError, one line listing the packaged names, otherwise."""
    path = Path(config)
    if path.exists():
        return path
    packaged = None
    if not path.is_absolute() and len(path.parts) == 1:
        packaged = CONFIGS / (path.name if path.suffix == ".yaml" else f"{path.name}.yaml")
    elif not path.is_absolute() and path.parts[0] == "configs":
        packaged = ROOT / path
    if packaged is not None and packaged.is_file():
        return packaged
    raise ValueError(f"{config}: no such config file, nor a packaged config of that name "
                     f"(packaged: {', '.join(config_names()) or 'none'})")


def suite_reference(name: str) -> tuple[Path, str]:
    """The committed results folder of suite ``name`` and where it was found: ``results/<name>``
    of the working folder when it holds a run.json (a checkout: a maintainer's rebuild is seen),
    else the package's copy."""
    here = Path("results") / name
    if (here / "run.json").is_file():
        return here, "the working folder's"
    return ROOT / "results" / name, "the installed package's"

"""``pipealign list``: what a user can name in a config. The registered controllers, each with
its config's fields (type, default, meaning), and the shipped configs with their purpose (a
config's purpose is its leading comment, the way every shipped config opens)."""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import yaml

from pipealign.benchmarks.spec.packaged import CONFIGS
from pipealign.benchmarks.spec.purpose import config_purpose
from pipealign.envs.files import strict_json


def _first_line(text: str | None) -> str:
    return " ".join((text or "").strip().split("\n\n")[0].split())


def controllers() -> list[dict]:
    """Every registered controller: name, module, whether it reads the truth, what it is and
    the fields of its ``Config`` (a config's ``controllers[i].config`` takes these)."""
    from pipealign.controllers.base import REGISTRY

    out = []
    for name, cls in sorted(REGISTRY.items()):
        fields = []
        for field, info in cls.Config.model_fields.items():
            default = None if info.is_required() else info.get_default(call_default_factory=True)
            fields.append({"field": field, "type": _type_name(info.annotation),
                           "default": default if _plain(default) else repr(default),
                           "required": info.is_required(), "description": info.description or ""})
        module = inspect.getmodule(cls)
        out.append({"name": name, "module": cls.__module__, "uses_ground_truth": cls.uses_ground_truth,
                    "about": _first_line(cls.__doc__) or _first_line(module.__doc__ if module else ""),
                    "fields": fields})
    return out


def _plain(value) -> bool:
    try:
        json.dumps(value)
        return True
    except TypeError:
        return False


def _type_name(annotation) -> str:
    name = getattr(annotation, "__name__", None)
    if name and not str(annotation).startswith("typing."):
        return name
    return str(annotation).replace("typing.", "")


def configs(folder: Path = Path("configs")) -> list[dict]:
    """The YAML configs in ``folder`` (not ``parts/`` and ``tuned/``, which configs include),
    with their kind (bench, train or tune, from their top-level keys) and purpose. Where the
    working folder has no ``configs/`` (outside a checkout), the package's, each listed by the
    name that runs it (``pipealign bench quick``)."""
    paths = sorted(Path(folder).glob("*.yaml"))
    by_name = not paths and Path(folder) == Path("configs")
    if by_name:
        paths = sorted(CONFIGS.glob("*.yaml"))
    if not paths:
        raise ValueError(f"--configs {folder}: no configs (*.yaml) in it")
    out = []
    for path in paths:
        try:
            doc = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not YAML ({exc})") from None
        keys = set(doc) if isinstance(doc, dict) else set()
        kind = ("train" if keys & {"train", "ppo", "randomisation", "algorithm"}
                else "tune" if "tuning" in keys else "bench")
        out.append({"config": path.stem if by_name else str(path), "kind": kind,
                    "purpose": config_purpose(path)})
    return out


def list_command(args) -> int:
    what = {}
    if args.what in ("all", "controllers"):
        what["controllers"] = controllers()
    if args.what in ("all", "configs"):
        what["configs"] = configs(Path(args.configs))
    if args.json:
        print(strict_json(what, indent=1), end="")
        return 0
    if "controllers" in what:
        print("controllers (controllers: [{name: ..., config: {field: value}}]):")
        for c in what["controllers"]:
            truth = "  [reads the truth: an oracle]" if c["uses_ground_truth"] else ""
            print(f"\n  {c['name']}  ({c['module']}){truth}\n    {c['about']}")
            for f in c["fields"]:
                default = "required" if f["required"] else f"default {f['default']!r}"
                about = f"  {f['description']}" if f["description"] else ""
                print(f"    {f['field']}: {f['type']}, {default}{about}")
    if "configs" in what:
        print("\nconfigs (pipealign bench / tune / train CONFIG):" if "controllers" in what
              else "configs (pipealign bench / tune / train CONFIG):")
        width = max((len(c["config"]) for c in what["configs"]), default=0)
        for c in what["configs"]:
            print(f"  {c['config']:<{width}}  {c['kind']:<5}  {c['purpose']}")
    return 0

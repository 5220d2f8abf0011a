"""A griffe extension (mkdocs.yml's mkdocstrings ``extensions``): the Sphinx roles in the
docstrings (``:class:`X```, ``:func:`~a.b.f```, ...) become cross-references on the API pages.

mkdocstrings' sphinx docstring style parses the field lists (``:param x:``) but leaves inline
roles to Markdown, which shows them as text (``:class:`` before the name). Each role is
rewritten to an autorefs reference of the object it names, resolved as Sphinx would: a dotted
path as it is, else a member of the class or module the docstring sits in (an imported name
followed to where it is defined). The reference is optional: a link where the object has a
page, plain code where it has none (a private helper), so a strict build does not fail on it.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const):`(~?)([\w.]+)(\(\))?`")


def _lookup(pkg: griffe.Module, path: str):
    if path == pkg.path:
        return pkg
    if not path.startswith(pkg.path + "."):
        return None
    try:
        return pkg[path[len(pkg.path) + 1:]]
    except (KeyError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def resolve(target: str, obj, pkg: griffe.Module) -> str | None:
    """The full path of the object ``target`` names from ``obj``'s docstring, or None."""
    scopes = [target]
    scope = obj if obj.is_class or obj.is_module else obj.parent
    while scope is not None:
        scopes.append(f"{scope.path}.{target}")
        scope = scope.parent
    for path in scopes:
        found = _lookup(pkg, path)
        if found is not None:
            try:
                return found.final_target.path if found.is_alias else found.path
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                return None
    return None


def rewrite(text: str, obj, pkg: griffe.Module) -> str:
    """``text`` with each role replaced by an optional cross-reference (``resolve``), or by the
    name as code when it names nothing of ``pkg``."""

    def one(match: re.Match) -> str:
        short, target, call = match.group(1), match.group(2), match.group(3) or ""
        title = (target.rsplit(".", 1)[-1] if short else target) + call
        path = resolve(target, obj, pkg)
        if path is None:
            return f"`{title}`"
        return f'<autoref identifier="{path}" optional><code>{title}</code></autoref>'

    return ROLE.sub(one, text)


def _walk(obj):
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _walk(member)


class SphinxRoles(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        for obj in _walk(pkg):
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = rewrite(obj.docstring.value, obj, pkg)

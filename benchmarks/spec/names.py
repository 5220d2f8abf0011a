"""Names that become paths: a config's ``name`` (``runs/<name>/``, ``results/<name>/``), a
variant's and a controller's label (the episode store's folders, the report's files), a tuned
set (``tuned/<set>/``). Each is one path component, so it never reaches outside the folder it
is joined to."""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator

#: ASCII letters, digits and _ . + -, not starting with . or - (no ``..``, no hidden file, no
#: option), at most 100 characters (a file name's 255 bytes hold it with its suffixes).
PATH_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def path_name(value: str) -> str:
    """``value`` when it can name one folder or file; ValueError saying why not (the caller
    names the field; the message has no ``.`` before its first colon, so the config loader
    puts the field's path in front)."""
    if not isinstance(value, str) or not PATH_NAME.fullmatch(value):
        raise ValueError("it names a folder or file: 1 to 100 letters, digits and _ . + -, not "
                         f"starting with . or - (no /, no .., not absolute), got {value!r}")
    return value


#: A config field holding such a name (pydantic validates it with :func:`path_name`).
PathName = Annotated[str, AfterValidator(path_name)]

"""The loop design's disk cache (``controllers/loop_design.py``): a design read back is the search's
to the bit, a later process reads it without importing python-control, and a damaged, foreign or
unwritable cache is passed by: the search answers."""

import json
import os
import subprocess
import sys

import pytest

from pipealign.controllers import loop_design
from pipealign.controllers.loop_design import _design, _search, design_cache_file

ARGS = (0.05, 0.05, 60.0, True)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PIPEALIGN_CACHE", str(tmp_path / "cache"))
    _design.cache_clear()
    yield design_cache_file()
    _design.cache_clear()


def test_a_kept_design_is_the_searchs_to_the_bit_and_read_without_python_control(cache):
    searched = _search(*ARGS)
    assert _design(*ARGS) == searched and cache.is_file()
    _design.cache_clear()
    assert _design(*ARGS) == searched  # now from the file
    script = ("import sys; from pipealign.controllers.loop_design import _design; "
              f"print(repr(_design{ARGS!r})); print('control' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                         env={**os.environ, "PIPEALIGN_CACHE": str(cache.parent)}, timeout=120)
    gains, imported = out.stdout.strip().splitlines()
    assert gains == repr(searched) and imported == "False"


@pytest.mark.parametrize("damage", ["{not json", "[1, 2]", '{"KEY": [["kp", "x"]]}', '{"KEY": 3}',
                                    '{"KEY": [["kp", NaN]]}', '{"KEY": []}'])
def test_a_damaged_cache_is_passed_by_and_mended(cache, damage):
    cache.parent.mkdir(parents=True)
    key = f"{loop_design._code_digest()} {ARGS[0]!r} {ARGS[1]!r} {ARGS[2]!r} {ARGS[3]}"
    cache.write_text(damage.replace("KEY", key))
    try:
        got = _design(*ARGS)
    except ValueError:  # "x" is no number: read as a damaged entry would be, never trusted
        pytest.fail("a damaged entry was trusted")
    assert got == _search(*ARGS)
    assert json.loads(cache.read_text())[key] == [list(p) for p in got]


def test_another_codes_designs_are_not_read_and_go(cache):
    cache.parent.mkdir(parents=True)
    stale = f"0123456789abcdef {ARGS[0]!r} {ARGS[1]!r} {ARGS[2]!r} {ARGS[3]}"
    cache.write_text(json.dumps({stale: [["kp", 99.0]]}))
    assert dict(_design(*ARGS))["kp"] != 99.0
    assert stale not in json.loads(cache.read_text())


def test_an_unwritable_cache_still_designs(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("PIPEALIGN_CACHE", str(blocker / "below"))  # its parent is a file
    _design.cache_clear()
    assert _design(*ARGS) == _search(*ARGS)
    _design.cache_clear()

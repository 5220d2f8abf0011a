"""The line a run ends with about its failed episodes: how many failed, of which entry, and the
first one's reason, readable (``act returned shape (3,), want (2,)``, not a traceback), and
whether an entry failed every episode, which makes ``bench`` and ``evaluate`` exit 1: a table of
zeros is no result."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

#: Errors whose message says it all: the class name is left out of the reason.
_WORDED = {"ValueError", "ControllerFault", "ObservationKeyError", "RuntimeError"}
_LAST_LINE = re.compile(r"^([A-Za-z_][\w.]*): (.+)$", re.S)


def reason(failure: str) -> str:
    """An episode's failure (its traceback, or its last line as ``episodes.csv`` records it) as
    one readable line: ``ValueError: act returned ...`` becomes ``act returned ...``, a class of a
    module loses the module (``pipealign.benchmarks.running.episode.ControllerFault: x`` is
    ``x``), other errors keep their class's name (``KeyError: 'k'``)."""
    lines = failure.strip().splitlines()
    frames = [i for i, line in enumerate(lines) if line.startswith('  File "')]
    if frames:  # a whole traceback: the exception after its last frame (and that frame's code)
        rest = lines[frames[-1] + 1:]
        while rest and rest[0].startswith("    "):
            rest = rest[1:]
        lines = rest or lines[-1:]
    m = _LAST_LINE.match(text := " ".join(line.strip() for line in lines))
    if not m:
        return text
    module, _, name = m.group(1).rpartition(".")
    own = module.split(".")[0] == "pipealign"  # the harness's own errors are worded to be read
    return m.group(2) if own or name in _WORDED else f"{name}: {m.group(2)}"


@dataclass
class Failures:
    """The crashed episodes of a run (``episodes.csv``'s ``failed``), by entry."""

    counts: dict[str, list[int]] = field(default_factory=dict)  # label -> [failed, episodes]
    first: tuple[str, str, str, str] | None = None  # label, task, scenario, reason

    def add(self, label: str, task: str, scenario: str, failure: str | None) -> None:
        """One episode; ``failure`` is None when it ran to its end."""
        n = self.counts.setdefault(label, [0, 0])
        n[1] += 1
        if failure is not None:
            n[0] += 1
            if self.first is None:
                self.first = (label, task, scenario, reason(failure) or "no reason recorded")

    @classmethod
    def of_rows(cls, rows) -> Failures:
        """From ``episodes.csv``'s rows (``controller``, ``variant``, ``scenario``, ``failed``,
        ``failure``), typed or as read."""
        out = cls()
        for r in rows:
            failed = r["failed"] in (True, "True")
            out.add(r["controller"], r["variant"], r["scenario"], r["failure"] if failed else None)
        return out

    @classmethod
    def of_results(cls, results: dict) -> Failures:
        """From the runner's ``{(task, label, scenario, seed): stored episode}``."""
        out = cls()
        for (task, label, scenario, *_), res in results.items():
            out.add(label, task, scenario, None if res["ok"] else res.get("traceback", ""))
        return out

    @property
    def failed(self) -> int:
        return sum(f for f, _ in self.counts.values())

    @property
    def episodes(self) -> int:
        return sum(n for _, n in self.counts.values())

    def all_failed(self) -> list[str]:
        """The entries whose every episode failed."""
        return [k for k, (f, n) in self.counts.items() if n and f == n]

    def _first(self) -> str:
        label, task, scenario, why = self.first
        return f"the first: {why} ({label}, {task}, {scenario})"

    def line(self) -> str:
        """``N of M episodes failed (entry K of L, ...); the first: REASON (entry, task,
        scenario)``, or ``none of M episodes failed``."""
        if not self.failed:
            return f"none of {self.episodes} episodes failed"
        per = ", ".join(f"{k} {f} of {n}" for k, (f, n) in self.counts.items() if f)
        return f"{self.failed} of {self.episodes} episodes failed ({per}); {self._first()}"

    def verdict(self) -> str | None:
        """The error a run ends with when an entry failed every episode (``every episode of
        E failed (N of N); the first: ...``), else None."""
        dead = self.all_failed()
        if not dead:
            return None
        counts = ", ".join(f"{self.counts[k][0]} of {self.counts[k][1]}" for k in dead)
        return f"every episode of {', '.join(dead)} failed ({counts}); {self._first()}"

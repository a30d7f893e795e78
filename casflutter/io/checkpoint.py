"""A long study's JSON record, written after every part so that a re-run resumes it."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path


class Checkpoint:
    """JSON record of named parts: a part already in the file is not computed again.

    ``header`` identifies the run (case, grid, sample count, ...): a file written under
    another header is started afresh rather than mixed with this run. The file is
    replaced atomically, so an interrupted write leaves the previous record.

    >>> ck = Checkpoint(path, {"case": "transport_wing", "level": "tiny"})
    >>> onset = ck.part("onset", compute_onset)      # computed once, then read back
    """

    def __init__(self, path, header: dict):
        self.path = Path(path)
        self.header = json.loads(json.dumps(header, default=float))   # as stored
        self.data = json.loads(self.path.read_text()) if self.path.exists() else {}
        if self.data.get("header") != self.header:
            self.data = {"header": self.header}

    def save(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(self.data, indent=1, default=float))
        os.replace(tmp, self.path)

    def part(self, name: str, compute):
        """The stored value of part ``name``, else ``compute()`` stored with its wall time
        (``timing_s[name]``, s)."""
        if name not in self.data:
            t0 = time.perf_counter()
            self.data[name] = compute()
            self.data.setdefault("timing_s", {})[name] = time.perf_counter() - t0
            self.save()
        return self.data[name]

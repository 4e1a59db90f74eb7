"""The result a study returns when its natural form is a record of named numbers (the absorber
studies): a frozen, read-only mapping, so ``result["points"]`` reads as before, with ``to_dict()``
(JSON-ready, keys starting with ``_`` left out: arrays kept for plots) and ``to_json()``."""
from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

from avc.io import to_jsonable


@dataclass(frozen=True, eq=False)
class StudyResult(Mapping):
    data: dict

    def __getitem__(self, key):
        return self.data[key]

    def __iter__(self):
        return iter(self.data)

    def __len__(self) -> int:
        return len(self.data)

    def to_dict(self) -> dict:
        """Plain Python (numpy to lists, non-finite floats to None), private ``_`` keys left out."""
        return to_jsonable({k: v for k, v in self.data.items() if not str(k).startswith("_")})

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)

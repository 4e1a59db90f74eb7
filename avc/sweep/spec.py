"""The sweep spec: a TOML file (or dict) validated into a :class:`SweepSpec`, its Cartesian grid of
cases and their stable ids (first 12 hex digits of the SHA-256 of the canonical JSON)."""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from avc.errors import InputError

SPEC_TABLES = ("sweep", "grid", "fixed")
SWEEP_KEYS = ("name", "kind", "scenario")
ID_DIGITS = 12
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)?$")


def encode_inf(obj):
    """``obj`` with every float +-inf written as the string "inf" / "-inf" (recursively): JSON has no
    infinity, and a numeric case key never takes a string, so the encoding is unambiguous."""
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"
    if isinstance(obj, dict):
        return {k: encode_inf(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [encode_inf(v) for v in obj]
    return obj


def canonical_json(obj) -> str:
    """The JSON text that ids and digests are computed from (sorted keys, no spaces; inf as "inf")."""
    return json.dumps(encode_inf(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_id(case: dict) -> str:
    """Stable id of a case: first 12 hex digits of the SHA-256 of its canonical JSON."""
    return hashlib.sha256(canonical_json(case).encode("utf-8")).hexdigest()[:ID_DIGITS]


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec. ``grid`` maps each key to a tuple of values (in file order)."""

    name: str
    kind: str
    scenario: str | None            # absolute path of the scenario file, or None (built-in baseline)
    grid: dict
    fixed: dict = field(default_factory=dict)

    @property
    def n_cases(self) -> int:
        return math.prod(len(v) for v in self.grid.values())

    def cases(self) -> list:
        """Every case of the grid, in grid order (last grid key varies fastest)."""
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            case = {"kind": self.kind, **dict(zip(keys, values)), **self.fixed}
            out.append(case)
        return out

    def to_dict(self) -> dict:
        """JSON-ready (inf as "inf", see :func:`encode_inf`)."""
        return encode_inf({"name": self.name, "kind": self.kind, "scenario": self.scenario,
                           "grid": {k: list(v) for k, v in self.grid.items()}, "fixed": dict(self.fixed)})

    def digest(self) -> str:
        """SHA-256 of the normalised spec plus the scenario file's bytes: a resume must match it."""
        h = hashlib.sha256(canonical_json(self.to_dict()).encode("utf-8"))
        if self.scenario is not None:
            h.update(Path(self.scenario).read_bytes())
        return h.hexdigest()


def _check_value(where: str, v):
    """A case value is a string, bool, finite-or-infinite number, or a flat list of those."""
    if isinstance(v, (str, bool, int)):
        return v
    if isinstance(v, float):
        if math.isnan(v):
            raise InputError(f"{where}: nan is not allowed", parameter=where)
        return v
    if isinstance(v, list) and all(isinstance(x, (str, bool, int, float)) and not
                                   (isinstance(x, float) and math.isnan(x)) for x in v):
        return list(v)
    raise InputError(f"{where}: expected a string, number, bool or flat list of those, got {v!r}", parameter=where)


def _known_case_keys(kind: str):
    """Per-kind plain (non-dotted) case keys if avc.studies.cases publishes them (``CASE_KEYS``), else None."""
    import avc.studies.cases as cases

    table = getattr(cases, "CASE_KEYS", None)
    if isinstance(table, dict) and kind in table:
        return set(table[kind]) | {"kind"}
    return None


def _check_key(table: str, key, kind: str, scenario_keys: set, plain_keys):
    if not isinstance(key, str) or not _KEY_RE.match(key):
        raise InputError(f"[{table}] {key!r}: a case key is a name or section.name")
    if key == "kind":
        raise InputError(f"[{table}] kind: set the case kind once, as [sweep] kind")
    if "." in key:
        if key not in scenario_keys:
            raise InputError(f"[{table}] {key!r}: unknown scenario key; `avc modes --list-keys` lists them")
    elif plain_keys is not None and key not in plain_keys:
        raise InputError(f"[{table}] {key!r}: not a key of the {kind!r} kind; allowed: "
                         f"{', '.join(sorted(plain_keys - {'kind'}))} or a scenario key section.name")


def _check_case_value(table: str, key: str, kind: str, v):
    """A grid or fixed value checked against its key's range before any case runs: scenario keys by
    avc.schema, plain keys by avc.studies.cases.check_case_value. One-line InputError naming both."""
    from avc.errors import AvcError
    from avc.schema import schema_key
    from avc.studies.cases import check_case_value

    try:
        if "." in key:
            schema_key(key).check(key, v)
        else:
            check_case_value(kind, key, v)
    except AvcError as exc:
        msg = str(exc).splitlines()[0]
        msg = msg if msg.startswith(key) else f"{key}: {msg}"
        raise InputError(f"[{table}] {msg}") from None


def load_spec(spec, base_dir=None) -> SweepSpec:
    """Validate a spec (a TOML path or a dict already parsed) into a :class:`SweepSpec`.

    A relative ``scenario`` path is taken relative to the spec file (to ``base_dir``, default the
    current folder, for a dict). Every problem is an :class:`InputError` naming the key.
    """
    from avc.studies.cases import CASE_KINDS
    from avc.scenario import all_keys, load_scenario

    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        if not path.is_file():
            raise InputError(f"spec: file not found: {path}", parameter="spec")
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"spec {path}: not valid TOML ({' '.join(str(exc).split())})") from None
        except RecursionError:      # tomllib recurses per level of nested arrays or inline tables
            raise InputError(f"spec {path}: nested too deeply to read (arrays or inline tables hundreds of "
                             "levels deep); a sweep spec holds numbers, strings and flat lists") from None
        except UnicodeDecodeError as exc:
            raise InputError(f"spec {path}: not UTF-8 text (byte {exc.start}); a sweep spec is a UTF-8 TOML file") \
                from None
        base = path.resolve().parent
    elif isinstance(spec, dict):
        data = spec
        base = Path(base_dir or os.getcwd()).resolve()
    else:
        raise InputError(f"spec: expected a TOML path or a dict, got {type(spec).__name__}", parameter="spec")

    for table in data:
        if table not in SPEC_TABLES:
            raise InputError(f"spec: unknown table [{table}]; allowed: {', '.join(SPEC_TABLES)}", parameter="spec")
        if not isinstance(data[table], dict):
            raise InputError(f"spec: [{table}] must be a table", parameter="spec")
    sw = data.get("sweep")
    if sw is None:
        raise InputError("spec: missing [sweep] table (with at least name = \"...\")", parameter="spec")
    for k in sw:
        if k not in SWEEP_KEYS:
            raise InputError(f"[sweep] {k!r}: unknown key; allowed: {', '.join(SWEEP_KEYS)}")
    name = sw.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise InputError(f"[sweep] name: expected a name of letters, digits, '_', '.', '-', got {name!r}")
    kind = sw.get("kind", "frequency")
    if kind not in CASE_KINDS:
        raise InputError(f"[sweep] kind: unknown case kind {kind!r}; allowed: {', '.join(CASE_KINDS)}")
    scenario = sw.get("scenario")
    if scenario is not None:
        if not isinstance(scenario, str) or not scenario:
            raise InputError(f"[sweep] scenario: expected a file path, got {scenario!r}")
        p = Path(scenario)
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise InputError(f"[sweep] scenario: file not found: {p}")
        load_scenario(p)                       # a bad scenario file fails here, before any case runs
        scenario = str(p.resolve())

    grid_in = data.get("grid")
    if not grid_in:
        raise InputError("spec: missing or empty [grid] table (case key -> list of values)", parameter="spec")
    scenario_keys = set(all_keys())
    plain_keys = _known_case_keys(kind)
    grid = {}
    for key, values in grid_in.items():
        _check_key("grid", key, kind, scenario_keys, plain_keys)
        if not isinstance(values, list):
            raise InputError(f"[grid] {key}: expected a list of values, got {values!r}")
        if not values:
            raise InputError(f"[grid] {key}: empty list; give at least one value")
        vals = tuple(_check_value(f"[grid] {key}", v) for v in values)
        for v in vals:
            _check_case_value("grid", key, kind, v)
        seen = set()
        for v in vals:
            c = canonical_json(v)
            if c in seen:
                raise InputError(f"[grid] {key}: value {v!r} is listed twice")
            seen.add(c)
        grid[key] = vals
    fixed = {}
    for key, v in (data.get("fixed") or {}).items():
        _check_key("fixed", key, kind, scenario_keys, plain_keys)
        if key in grid:
            raise InputError(f"[fixed] {key}: also in [grid]; a key is either fixed or swept")
        fixed[key] = _check_value(f"[fixed] {key}", v)
        _check_case_value("fixed", key, kind, v)
    if "mu" in {**grid, **fixed} and "mu_fraction" in {**grid, **fixed}:
        raise InputError("spec: give mu (absolute step) or mu_fraction (of the computed bound), not both",
                         parameter="spec")
    return SweepSpec(name=name, kind=kind, scenario=scenario, grid=grid, fixed=fixed)

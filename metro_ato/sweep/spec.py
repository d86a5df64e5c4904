"""The sweep spec: a YAML file naming what varies and what runs for each point.

    study: table8_delay_grid         # optional name (default: the file's stem)
    run: track                       # plan | track | plan+track
    fixed: {line: qingdao, trip_time_s: 153}   # values every point shares
    grid:                            # every combination, in this order
      delay_s: [0.5, 0.8, 1.0, 1.2]
      lag_s: {from: 0.1, to: 0.4, step: 0.1}
    cases:                           # listed combinations, crossed with the grid
      - {controller: pid, dt_s: 0.02}
    random:                          # seeded draws, crossed with grid and cases
      count: 250
      seed: 7
      draws:
        mass_error_pct: {normal: [0, 5], clip: [-15, 15]}
        seed: {integers: [0, 1000000]}

This module checks the structure and the type of every value; `metro_ato.sweep.expand`
checks the values against the core (ranges, names of lines, trip times) point by point.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from metro_ato.control.registry import CONTROLLERS
from metro_ato.errors import MetroAtoError
from metro_ato.model.energy import OBJECTIVES
from metro_ato.model.line import DIRECTIONS
from metro_ato.io.parsing import parse_yaml
from metro_ato.names import did_you_mean, one_of
from metro_ato.planning.api import METHODS
from metro_ato.planning.problem import SPEED_LIMIT_KINDS
from metro_ato.sweep.params import INPUTS, RUN_KINDS, input_names

TOP_FIELDS = ("study", "description", "run", "fixed", "grid", "cases", "random")
RANDOM_FIELDS = ("count", "seed", "draws")
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
SECTION = "section"           # spec field: [from_stop, to_stop] or "all"
ALL_SECTIONS = "all"
REFERENCES = ("plan", "coast")
CHOICES: dict[str, tuple[str, ...]] = {
    "direction": DIRECTIONS, "speed_limit": tuple(SPEED_LIMIT_KINDS),
    "reference": REFERENCES, "method": tuple(METHODS), "controller": tuple(CONTROLLERS),
    "objective": OBJECTIVES,
}
MAX_POINTS = 1_000_000
MAX_RANGE_VALUES = 100_000


class SpecError(MetroAtoError):
    """A bad sweep spec: names the file, the field and what is allowed."""

    def __init__(self, path: str, where: str, message: str) -> None:
        self.path, self.where = path, where
        super().__init__(f"{path}: {where}: {message}" if where else f"{path}: {message}")


@dataclass(frozen=True)
class Draw:
    """A seeded random draw of one field: uniform [lo, hi), normal (mean, std) clipped to
    `clip`, integers [lo, hi), or a uniform choice among values."""

    distribution: str
    args: tuple
    clip: tuple[float, float] | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec: fixed fields, grid, cases and random draws."""
    path: str
    name: str
    run: str
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    cases: list[dict[str, Any]]
    random_count: int
    random_seed: int
    draws: dict[str, Draw]
    folder: Path = field(default=Path("."))   # relative line/train files are read from here

    @property
    def digest(self) -> str:
        """Identifies the study: the parsed spec (comments and layout do not count)."""
        body = {"run": self.run, "fixed": self.fixed, "grid": self.grid, "cases": self.cases,
                "random": [self.random_count, self.random_seed,
                           {k: [d.distribution, list(d.args), d.clip]
                            for k, d in self.draws.items()}]}
        text = json.dumps(body, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def varied(self) -> list[str]:
        """The fields set by the grid and the cases (the groups of a report)."""
        names = list(self.grid)
        for case in self.cases:
            names += [k for k in case if k not in names]
        return names


def load_spec(path: str) -> SweepSpec:
    """Read and check a spec file; raises SpecError naming the field."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(path, "", "no such file: expected a sweep spec (.yaml)")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(path, "", f"cannot read it ({exc}): expected a UTF-8 YAML file") from None
    doc = parse_yaml(text, path)
    return parse_spec(doc, path, folder=p.resolve().parent)


def parse_spec(doc: Any, path: str, folder: Path = Path(".")) -> SweepSpec:
    """The spec in `doc` (read from `path`), or SpecError naming the field."""
    if not isinstance(doc, dict):
        raise SpecError(path, "", f"a {type(doc).__name__} at the top: expected a mapping with "
                        f"fields {', '.join(TOP_FIELDS)}")
    _known(path, "", doc, TOP_FIELDS)
    run = doc.get("run")
    if run not in RUN_KINDS:
        raise SpecError(path, "run", f"{run!r} is not allowed: expected "
                        + one_of(str(run), RUN_KINDS))
    allowed = [n for n in input_names(run) if n not in ("from_stop", "to_stop")] + [SECTION]
    fixed = _mapping(path, "fixed", doc.get("fixed", {}), empty_ok=True)
    for name, value in fixed.items():
        _field(path, f"fixed.{name}", name, run, allowed)
        fixed[name] = _value(path, f"fixed.{name}", name, value)
    grid = {}
    if "grid" in doc:
        for name, values in _mapping(path, "grid", doc["grid"]).items():
            _field(path, f"grid.{name}", name, run, allowed)
            grid[name] = _grid_values(path, f"grid.{name}", name, values)
    cases = []
    if "cases" in doc:
        raw = doc["cases"]
        if not isinstance(raw, list) or not raw:
            raise SpecError(path, "cases", f"{_shown(raw)} is not allowed: expected a non-empty "
                            "list of mappings")
        for k, case in enumerate(raw):
            case = _mapping(path, f"cases[{k}]", case)
            for name, value in case.items():
                _field(path, f"cases[{k}].{name}", name, run, allowed)
                if name == SECTION and value == ALL_SECTIONS:
                    raise SpecError(path, f"cases[{k}].{name}", "'all' is for fixed or grid; "
                                    "a case lists one [from_stop, to_stop]")
                case[name] = _value(path, f"cases[{k}].{name}", name, value)
            cases.append(case)
    count, seed, draws = 1, 0, {}
    if "random" in doc:
        count, seed, draws = _random(path, doc["random"], run, allowed)
    _no_field_twice(path, fixed, grid, cases, draws)
    if "trip_time_s" not in _all_fields(fixed, grid, cases, draws) and \
            "trip_time_factor" not in _all_fields(fixed, grid, cases, draws):
        raise SpecError(path, "fixed", "no trip time: set trip_time_s (T_D [s]) or "
                        "trip_time_factor (T_D / minimum running time) in fixed, grid, cases "
                        "or random")
    name = doc.get("study", Path(path).stem)
    if not isinstance(name, str) or not name.strip():
        raise SpecError(path, "study", f"{_shown(name)} is not allowed: expected a name")
    return SweepSpec(path=path, name=name, run=run, fixed=fixed, grid=grid, cases=cases,
                     random_count=count, random_seed=seed, draws=draws, folder=folder)


def _all_fields(fixed, grid, cases, draws) -> set[str]:
    names = set(fixed) | set(grid) | set(draws)
    for case in cases:
        names |= set(case)
    return names


def _no_field_twice(path, fixed, grid, cases, draws) -> None:
    seen: dict[str, str] = {}
    for where, names in (("fixed", fixed), ("grid", grid), ("random.draws", draws)):
        for name in names:
            if name in seen:
                raise SpecError(path, f"{where}.{name}", f"also set in {seen[name]}: set each "
                                "field in one place (fixed, grid, cases or random)")
            seen[name] = where
    for k, case in enumerate(cases):
        for name in case:
            if name in seen and not seen[name].startswith("cases"):
                raise SpecError(path, f"cases[{k}].{name}", f"also set in {seen[name]}: set "
                                "each field in one place (fixed, grid, cases or random)")


def _known(path: str, where: str, doc: dict, allowed) -> None:
    for key in doc:
        if key not in allowed:
            at = f"{where}.{key}" if where else str(key)
            raise SpecError(path, at, f"unknown field{did_you_mean(str(key), allowed)}; "
                            f"allowed: {', '.join(allowed)}")


def _mapping(path: str, where: str, value: Any, empty_ok: bool = False) -> dict:
    if value is None and empty_ok:
        return {}
    if not isinstance(value, dict):
        raise SpecError(path, where, f"{_shown(value)} is not allowed: expected a mapping of "
                        "field: value")
    if not value and not empty_ok:
        raise SpecError(path, where, "empty: expected at least one field")
    return {str(k): v for k, v in value.items()}


def _field(path: str, where: str, name: str, run: str, allowed: list[str]) -> None:
    if name in allowed:
        return
    if name in ("from_stop", "to_stop"):
        raise SpecError(path, where, f"'{name}' is set through section: [from_stop, to_stop] "
                        "(or section: all)")
    if name in INPUTS:
        raise SpecError(path, where, f"'{name}' has no effect in a '{run}' study (it is read "
                        f"by {INPUTS[name].stage} runs); allowed: {', '.join(allowed)}")
    raise SpecError(path, where, f"unknown field{did_you_mean(name, allowed)}; allowed: "
                    + ", ".join(allowed))


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _value(path: str, where: str, name: str, value: Any) -> Any:
    """One value of a field, checked against its type (and its names, for choices)."""
    if name == SECTION:
        return _section(path, where, value)
    spec = INPUTS[name]
    if value is None:
        if spec.nullable:
            return None
        raise SpecError(path, where, f"null is not allowed: expected {_expected(spec.kind)}")
    if spec.kind is bool:
        ok = isinstance(value, bool)
    elif spec.kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif spec.kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
            and math.isfinite(value)
        value = float(value) if ok else value
    else:
        ok = isinstance(value, str) and bool(value)
    if not ok:
        raise SpecError(path, where, f"{_shown(value)} is not allowed: expected "
                        + _expected(spec.kind))
    if name in CHOICES and value not in CHOICES[name]:
        raise SpecError(path, where, f"{value!r} is not allowed: expected "
                        + one_of(value, CHOICES[name]))
    return value


def _expected(kind: type) -> str:
    return {bool: "true or false", int: "an integer", float: "a finite number",
            str: "a non-empty name"}[kind]


def _section(path: str, where: str, value: Any) -> Any:
    if value == ALL_SECTIONS:
        return ALL_SECTIONS
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)
          and value[0] < value[1])
    if not ok:
        raise SpecError(path, where, f"{_shown(value)} is not allowed: expected [from_stop, "
                        "to_stop] (stop indices, from < to) or 'all' (every stop to the next)")
    return tuple(value)


def _grid_values(path: str, where: str, name: str, values: Any) -> list[Any]:
    if name == SECTION and values == ALL_SECTIONS:
        return [ALL_SECTIONS]
    if isinstance(values, dict):
        values = _range(path, where, name, values)
    if not isinstance(values, list):
        raise SpecError(path, where, f"{_shown(values)} is not allowed: expected a list of "
                        "values, {from: A, to: B, step: S} or {linspace: [A, B, N]}")
    if not values:
        raise SpecError(path, where, "an empty list: expected at least one value")
    out = [_value(path, f"{where}[{k}]", name, v) for k, v in enumerate(values)]
    for k, v in enumerate(out):
        if v in out[:k]:
            raise SpecError(path, f"{where}[{k}]", f"{_shown(v)} is listed twice: expected "
                            "distinct values")
    return out


def _range(path: str, where: str, name: str, spec: dict) -> list[float]:
    kind = INPUTS[name].kind if name in INPUTS else None
    if kind not in (int, float):
        raise SpecError(path, where, f"a range is for numeric fields; '{name}' takes a list")
    if set(spec) == {"linspace"}:
        args = spec["linspace"]
        if not (isinstance(args, list) and len(args) == 3 and _numbers(args[:2])
                and isinstance(args[2], int) and not isinstance(args[2], bool)
                and 1 <= args[2] <= MAX_RANGE_VALUES):
            raise SpecError(path, f"{where}.linspace", f"{_shown(args)} is not allowed: "
                            f"expected [first, last, count] with 1 <= count <= "
                            f"{MAX_RANGE_VALUES}")
        a, b, n = float(args[0]), float(args[1]), args[2]
        values = [a + (b - a) * k / (n - 1) for k in range(n)] if n > 1 else [a]
    elif set(spec) == {"from", "to", "step"}:
        a, b, step = spec["from"], spec["to"], spec["step"]
        if not _numbers([a, b, step]) or step <= 0 or b < a:
            raise SpecError(path, where, f"{_shown(spec)} is not allowed: expected numbers "
                            "from <= to and step > 0")
        n = int(math.floor((b - a) / step + 1e-9)) + 1
        if n > MAX_RANGE_VALUES:
            raise SpecError(path, where, f"{n} values: expected at most {MAX_RANGE_VALUES}")
        values = [round(a + k * step, 12) for k in range(n)]
    else:
        raise SpecError(path, where, f"{_shown(spec)} is not allowed: expected "
                        "{from: A, to: B, step: S} or {linspace: [A, B, N]}")
    return [int(round(v)) for v in values] if kind is int else values


def _numbers(values: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
               for v in values)


def _random(path: str, doc: Any, run: str, allowed: list[str]):
    doc = _mapping(path, "random", doc)
    _known(path, "random", doc, RANDOM_FIELDS)
    count, seed = doc.get("count"), doc.get("seed", 0)
    if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= MAX_POINTS):
        raise SpecError(path, "random.count", f"{_shown(count)} is not allowed: expected a "
                        f"number of draws in [1, {MAX_POINTS}]")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise SpecError(path, "random.seed", f"{_shown(seed)} is not allowed: expected an "
                        "integer >= 0")
    draws = {}
    for name, spec in _mapping(path, "random.draws", doc.get("draws")).items():
        where = f"random.draws.{name}"
        _field(path, where, name, run, allowed)
        if name == SECTION:
            raise SpecError(path, where, "sections are not drawn: list them in grid.section")
        draws[name] = _draw(path, where, name, spec)
    return count, seed, draws


def _draw(path: str, where: str, name: str, spec: Any) -> Draw:
    spec = _mapping(path, where, spec)
    kinds = [k for k in spec if k in DISTRIBUTIONS]
    extra = [k for k in spec if k not in DISTRIBUTIONS and k != "clip"]
    if len(kinds) != 1 or extra:
        raise SpecError(path, where, f"{_shown(spec)} is not allowed: expected one of "
                        "{uniform: [low, high]}, {normal: [mean, std], clip: [low, high]}, "
                        "{integers: [low, high]}, {choice: [values]}")
    kind, args = kinds[0], spec[kinds[0]]
    field_kind = INPUTS[name].kind
    if kind == "choice":
        if "clip" in spec:
            raise SpecError(path, f"{where}.clip", "clip is for normal draws")
        values = _grid_values(path, f"{where}.choice", name, args)
        return Draw("choice", tuple(values))
    if field_kind not in (int, float) or (kind == "integers") != (field_kind is int):
        want = "integers" if field_kind is int else ("uniform or normal" if field_kind is float
                                                     else "choice")
        raise SpecError(path, where, f"a {kind} draw does not fit '{name}': use {want}")
    if not (isinstance(args, list) and len(args) == 2 and _numbers(args)):
        raise SpecError(path, f"{where}.{kind}", f"{_shown(args)} is not allowed: expected "
                        "two numbers")
    lo, hi = args
    if kind == "normal":
        if hi < 0:
            raise SpecError(path, f"{where}.normal", f"std {hi} is not allowed: expected >= 0")
    elif (kind == "uniform" and hi < lo) or (kind == "integers" and hi <= lo):
        order = "low < high" if kind == "integers" else "low <= high"
        raise SpecError(path, f"{where}.{kind}", f"{_shown(args)} is not allowed: expected "
                        + order)
    clip = None
    if "clip" in spec:
        if kind != "normal":
            raise SpecError(path, f"{where}.clip", "clip is for normal draws")
        c = spec["clip"]
        if not (isinstance(c, list) and len(c) == 2 and _numbers(c) and c[0] <= c[1]):
            raise SpecError(path, f"{where}.clip", f"{_shown(c)} is not allowed: expected "
                            "[low, high] with low <= high")
        clip = (float(c[0]), float(c[1]))
    return Draw(kind, (lo, hi), clip)

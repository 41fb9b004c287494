"""Reading a scene: TOML text, ``--set dotted.path=value`` overrides (values parsed as TOML), and the
validation of the whole scene table by table (`parse_scene`), each table by its own module.
"""
from __future__ import annotations

import copy
import difflib
import tomllib
from pathlib import Path
from typing import Any

from . import schema as S
from .geometry import _bounding_box, _notch, _support, _symmetry, _weaken
from .loads import _initial_velocity, _load
from .materials import _body, _check_bodies, _composite, _material
from .probes import _probe
from .rigid import _rigid
from .schema import SceneError
from .settings import _output, _solver
from .types import NAMED_TABLES, Scene

TOP_KEYS = ("title", "units", "materials", "bodies", "supports", "symmetry", "loads", "weaken",
            "notches", "initial_velocity", "probes", "solver", "output", "rigid")

TOO_LONG = "holds an integer of more than 4300 digits (no scene value is one)"


def load_scene(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scene:
    """Read a TOML scene, apply ``dotted.key=value`` overrides, validate."""
    path = Path(path)
    try:
        if path.is_dir():
            raise SceneError("scene", str(path), "is a directory; give a scene file (.toml)")
        if not path.is_file():
            raise SceneError("scene", str(path), "file does not exist")
    except OSError as exc:
        raise SceneError("scene", str(path), f"cannot be read ({exc.strerror})") from None
    try:
        data = path.read_bytes()
        if data.startswith(b"\xef\xbb\xbf"):
            raise SceneError("scene", str(path), "starts with a UTF-8 byte-order mark (BOM); save it as UTF-8 "
                             "without BOM (TOML does not allow one)")
        raw = tomllib.loads(data.decode("utf-8"))
    except SceneError:
        raise
    except RecursionError:
        raise SceneError("scene", str(path), "nests tables or arrays too deeply to be a scene") from None
    except UnicodeDecodeError as exc:
        raise SceneError("scene", str(path), f"is not a UTF-8 text file (byte {exc.start}); a scene is TOML text") from None
    except OSError as exc:
        raise SceneError("scene", str(path), f"cannot be read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError("scene", str(path), f"is not valid TOML ({exc})") from None
    except ValueError:                          # Python's limit on integer digits
        raise SceneError("scene", str(path), TOO_LONG) from None
    try:
        raw_new = apply_overrides(raw, overrides)
        try:
            return parse_scene(raw_new)
        except SceneError as exc:
            raise _with_suggestion(exc, raw, raw_new) from None
    except RecursionError:
        raise SceneError("--set", None, "a value nests tables or arrays too deeply to be a scene field") from None


def _with_suggestion(exc: SceneError, raw: dict, raw_new: dict) -> SceneError:
    """An error inside a named entry that only --set created (a typo'd name): add the nearest
    existing names (difflib)."""
    parts = exc.field.split(".")
    if len(parts) < 2 or parts[0] not in NAMED_TABLES or not isinstance(raw.get(parts[0], {}), dict):
        return exc
    old = raw.get(parts[0], {})
    if parts[1] in old or parts[1] not in raw_new.get(parts[0], {}):
        return exc
    near = difflib.get_close_matches(parts[1], list(old), n=3, cutoff=0.5)
    hint = f"did you mean {' or '.join(repr(n) for n in near)}?" if near else f"existing: {', '.join(old) or 'none'}"
    return SceneError(exc.field, exc.value, f"{exc.allowed} ('{parts[0]}.{parts[1]}' was created by --set; {hint})")


def _override_path(key: str, item: str) -> list[str]:
    """The parts of a dotted key, TOML quoting allowed (bodies."beam".x = bodies.beam.x)."""
    try:
        node = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        raise SceneError("--set", item, "the key must be a dotted TOML key, e.g. bodies.beam.spacing") from None
    parts = []
    while isinstance(node, dict):
        (k, node), = node.items()
        parts.append(k)
    return parts


def apply_overrides(raw: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    raw = copy.deepcopy(raw)
    for item in overrides:
        if "=" not in item:
            raise SceneError("--set", item, "must look like dotted.path=value")
        key, text = item.split("=", 1)
        key = key.strip()
        if "\n" in item or "\r" in item:
            raise SceneError("--set", item, "holds a line break; a value is one line of TOML")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        except ValueError:
            raise SceneError("--set", key, TOO_LONG) from None
        parts = _override_path(key, item)
        node = raw
        for i, p in enumerate(parts[:-1]):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SceneError(".".join(parts[: i + 1]), node, "is not a table; cannot set a key inside it")
        node[parts[-1]] = value
    return raw


def parse_scene(raw: Any) -> Scene:
    """Validate a scene dictionary; raise `SceneError` naming the first bad field."""
    S.table(raw, "scene")
    S.keys(raw, TOP_KEYS, "")
    units = S.table(raw.get("units", {"system": "SI"}), "units")
    S.keys(units, ("system",), "units")
    S.choice(units, "system", "units", ("SI",), "SI")
    materials = {n: _material(n, m) for n, m in _named(raw, "materials", required=True).items()}
    bodies = {n: _body(n, b, materials) for n, b in _named(raw, "bodies", required=True).items()}
    _check_bodies(bodies)
    for n, m in list(materials.items()):
        if m.model == "composite":
            materials[n] = _composite(n, raw["materials"][n], materials, bodies)
    box = _bounding_box(bodies)
    solver = _solver(S.table(raw.get("solver", {}), "solver"))
    symmetry = {n: _symmetry(n, s, box) for n, s in _named(raw, "symmetry").items()}
    supports = {n: _support(n, s, box, bodies) for n, s in _named(raw, "supports").items()}
    loads = {n: _load(n, l, box, bodies) for n, l in _named(raw, "loads").items()}
    weaken = {n: _weaken(n, w, box) for n, w in _named(raw, "weaken").items()}
    notches = {n: _notch(n, c, box) for n, c in _named(raw, "notches").items()}
    vel = {n: _initial_velocity(n, v, box, bodies) for n, v in _named(raw, "initial_velocity").items()}
    rigid = {n: _rigid(n, r) for n, r in _named(raw, "rigid").items()}
    probes = {n: _probe(n, p, box, supports, rigid) for n, p in _named(raw, "probes").items()}
    output = _output(S.table(raw.get("output", {}), "output"))
    title = S.string(raw, "title", "", "untitled")
    return Scene(title, materials, bodies, supports, symmetry, loads, weaken, vel, probes, solver, output,
                 notches=notches, rigid=rigid, raw=raw)


def _named(raw: dict, key: str, required: bool = False) -> dict:
    d = raw.get(key)
    if d is None:
        if required:
            raise SceneError(key, None, "is required: at least one named table, e.g. [" + key + ".name]")
        return {}
    S.table(d, key)
    if required and not d:
        raise SceneError(key, d, "must hold at least one named table")
    for n, v in d.items():
        S.table(v, f"{key}.{n}")
    return d

"""Loading a project file with errors that name the file, the line, the key and the fix."""

from __future__ import annotations

import difflib
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occa_build.errors import UserError

_KEY = r'(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|\'[^\']*\')'
_DOTTED = rf"{_KEY}(?:\s*\.\s*{_KEY})*"
_HEADER = re.compile(rf"^\s*(\[\[?)\s*({_DOTTED})\s*\]\]?")
_ASSIGN = re.compile(rf"^\s*({_DOTTED})\s*=")


def _split_key(dotted: str) -> tuple[str, ...]:
    parts = re.findall(_KEY, dotted)
    return tuple(p[1:-1] if p[:1] in "\"'" else p for p in parts)


def key_lines(source: str) -> dict[tuple, int]:
    """Map key paths (tables, array-of-table items, keys) to the 1-based line they start on."""
    lines: dict[tuple, int] = {}
    table: tuple = ()
    counts: dict[tuple, int] = {}
    depth = 0
    for n, line in enumerate(source.splitlines(), 1):
        if depth == 0 and (m := _HEADER.match(line)):
            path = _split_key(m.group(2))
            if m.group(1) == "[[":
                idx = counts.get(path, -1) + 1
                counts[path] = idx
                table = (*path, idx)
            else:
                table = path
            lines.setdefault(table, n)
            lines.setdefault(path, n)
        elif depth == 0 and (m := _ASSIGN.match(line)):
            lines.setdefault((*table, *_split_key(m.group(1))), n)
        stripped = re.sub(r'"(?:[^"\\]|\\.)*"|\'[^\']*\'|#.*$', "", line)
        depth = max(0, depth + stripped.count("[") + stripped.count("{") - stripped.count("]") - stripped.count("}"))
    return lines


def _data_path(loc: tuple, data: Any) -> tuple:
    """Drop pydantic's union-tag steps from ``loc`` so it names keys as the user wrote them."""
    out, cur = [], data
    for i, part in enumerate(loc):
        if isinstance(cur, dict) and part in cur:
            out.append(part)
            cur = cur[part]
        elif isinstance(cur, list) and isinstance(part, int):
            out.append(part)
            cur = cur[part] if part < len(cur) else None
        elif i + 1 < len(loc) and isinstance(cur, dict) and loc[i + 1] in cur:
            continue
        elif isinstance(cur, dict) and isinstance(part, str) and not part[:1].isdigit() and "[" not in part:
            out.append(part)
            cur = None
        else:
            cur = None
    return tuple(out)


def _dotted(path: tuple) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s


def _fields_at(model: Any, path: tuple, data: Any) -> list[str]:
    """Valid key names of the table at ``path`` (following discriminated unions by ``kind``)."""
    from pydantic import BaseModel

    cur: Any = model
    node = data
    for part in path:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        fields = getattr(cur, "model_fields", {})
        if part not in fields:
            return []
        ann = fields[part].annotation
        node = node.get(part) if isinstance(node, dict) else None
        cands = [a for a in _flatten(ann) if isinstance(a, type) and issubclass(a, BaseModel)]
        kind = node.get("kind") if isinstance(node, dict) else None
        chosen = [c for c in cands if "kind" in c.model_fields and c.model_fields["kind"].default == kind]
        cur = (chosen or cands or [None])[0]
        if cur is None:
            return []
    return sorted(getattr(cur, "model_fields", {}))


def _flatten(ann: Any) -> list[Any]:
    from typing import get_args

    args = get_args(ann)
    if not args:
        return [ann]
    out = []
    for a in args:
        out += _flatten(a)
    return out


def _describe(err: dict[str, Any], path: tuple, data: Any, model: Any) -> str:
    kind, ctx, got = err["type"], err.get("ctx", {}), err.get("input")
    shown = repr(got) if isinstance(got, str) else _short(got)
    if kind == "extra_forbidden":
        valid = _fields_at(model, path[:-1], data)
        near = difflib.get_close_matches(str(path[-1]), valid, n=1, cutoff=0.5)
        hint = f" (did you mean '{near[0]}'?)" if near else (f" (valid keys: {', '.join(valid)})" if valid else "")
        return f"unknown key{hint}"
    if kind == "missing":
        return f"expected more items (item {path[-1]} is missing)" if path and isinstance(path[-1], int) else "required key is missing"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        if kind == "greater_than" and ctx.get("gt") == 0:
            return f"expected a positive number, got {shown}"
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        return f"expected a number {op} {bound}, got {shown}"
    if kind == "literal_error":
        expected = ctx.get("expected", "")
        options = re.findall(r"'([^']*)'", expected)
        near = difflib.get_close_matches(str(got), options, n=1, cutoff=0.5)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        return f"expected one of {expected}, got {shown}{hint}"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        expected = ctx.get("expected_tags", "")
        options = re.findall(r"'([^']*)'", expected)
        tag = ctx.get("tag", "")
        near = difflib.get_close_matches(str(tag), options, n=1, cutoff=0.5)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        return f"unknown kind {tag!r}, expected one of {expected}{hint}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected a whole number, got {shown}"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number, got {shown}"
    if kind in ("finite_number",):
        return f"expected a finite number, got {shown}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {shown}"
    if kind in ("string_type",):
        return f"expected a string, got {shown}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list, got {shown}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"expected a table, got {shown}"
    if kind == "too_long":
        return f"too many items (at most {ctx.get('max_length')})"
    if kind == "too_short":
        return f"too few items (at least {ctx.get('min_length')})"
    if kind == "string_too_long":
        return f"too long (at most {ctx.get('max_length')} characters)"
    if kind == "string_too_short":
        return "must not be empty" if ctx.get("min_length") == 1 else f"too short (at least {ctx.get('min_length')})"
    if kind == "string_pattern_mismatch":
        return f"{shown} does not match the pattern {ctx.get('pattern')}"
    msg = err["msg"]
    return msg[len("Value error, ") :] if msg.startswith("Value error, ") else msg[:1].lower() + msg[1:]


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, bool) else str(value).lower()
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class Loaded:
    """A validated project and where it came from."""

    spec: Any
    path: Path
    source: str
    data: dict[str, Any]

    @property
    def folder(self) -> Path:
        return self.path.parent

    def resolve(self, relative: str) -> Path:
        """A path named in the project file, relative to the file's folder."""
        return (self.folder / relative).resolve()


def locate_error(source_name: str, source: str, data: Any, err: dict[str, Any], model: Any) -> str:
    """``file:line: key.path: what was expected, got what`` for one pydantic error."""
    loc = tuple(err.get("loc", ()))
    msg_path: tuple = ()
    if err["type"] == "value_error" and (m := re.match(r"^Value error, ([a-z_]+(?:\.[a-z_]+)*): (.*)$", err["msg"])):
        msg_path = tuple(m.group(1).split("."))
        err = {**err, "msg": f"Value error, {m.group(2)}"}  # the message as written (it may start with a name)
    if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
        msg_path = ("kind",)
    path = _data_path(loc, data) + msg_path
    lines = key_lines(source)
    line = None
    for k in range(len(path), -1, -1):
        if path[:k] in lines:
            line = lines[path[:k]]
            break
    where = f"{source_name}:{line}" if line else source_name
    key = _dotted(path)
    what = _describe(err, path, data, model)
    return f"{where}: {key}: {what}" if key else f"{where}: {what}"


def load(path: str | Path, allow_outside: bool = False) -> Loaded:
    """Read and validate a project file; every problem becomes a one-line UserError."""

    path = Path(path)
    name = path.name
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: no such project file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, expected a project file (.toml)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        source = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise UserError(f"{name}:{line}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = tomllib.loads(source)
    except tomllib.TOMLDecodeError as exc:
        text = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", text)
        where = f"{name}:{m.group(1)}:{m.group(2)}" if m else name
        what = re.sub(r"\s*\(at line \d+, column \d+\)", "", text) if m else text
        raise UserError(f"{where}: invalid TOML: {what}") from None
    data.setdefault("project", {})
    if isinstance(data["project"], dict):
        data["project"].setdefault("name", path.stem)
    spec = validate(data, name, source, path.parent, allow_outside)
    return Loaded(spec, path, source, data)


def validate(data: dict[str, Any], name: str, source: str, folder: Path, allow_outside: bool = False,
             prefix: str = "") -> Any:
    """Validate project data; errors are located in ``source`` and start with ``prefix``."""
    from pydantic import ValidationError

    from occa_build.spec import Project

    try:
        return Project.model_validate(data, context={"folder": folder, "allow_outside": allow_outside})
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        located = [locate_error(name, source, data, e, Project) for e in errors]
        first = min(located, key=lambda m: int(m.split(":")[1]) if m.split(":")[1].isdigit() else 0)
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise UserError(prefix + first + more) from None

"""Design sweeps: expand a project's ``[sweep]`` table into validated variant specs, and
summarise their reports side by side."""

from __future__ import annotations

import copy
import csv
import io
import itertools
import math
from dataclasses import dataclass
from typing import Any

from occa_build.errors import UserError
from occa_build.load import Loaded, validate

# column -> dotted path in a variant's report.json
METRICS: tuple[tuple[str, str], ...] = (
    ("quads", "model.quads"),
    ("area_m2", "relax.area"),
    ("max_curvature", "relax.max_curvature"),
    ("rivets", "rivets"),
    ("parts", "parts"),
    ("sheets", "sheets"),
    ("utilization", "utilization"),
    ("mass_kg", "nesting.mass_kg"),
    ("cut_minutes", "cutting.machine_minutes"),
)


@dataclass(frozen=True)
class SweepVariant:
    name: str
    label: str
    overrides: dict[str, Any]
    spec: Any


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    cur = data
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise UserError(f"sweep: {dotted}: '{p}' is not a table")
        cur = nxt
    cur[parts[-1]] = value


def _label(overrides: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())


def expand(loaded: Loaded) -> list[SweepVariant]:
    """Every variant of the project's sweep, validated; budget checked before expansion."""
    from occa_build.driver import safe_name

    sweep, limit = loaded.spec.sweep, loaded.spec.limits.max_variants
    name = loaded.path.name
    if sweep.mode == "grid":
        if not sweep.parameters:
            raise UserError(f"{name}: sweep.parameters: no parameters to sweep (add e.g. "
                            f"\"sheet.width\" = [1000, 1200] under [sweep.parameters])")
        empty = [k for k, v in sweep.parameters.items() if not v]
        if empty:
            raise UserError(f"{name}: sweep.parameters.{empty[0]}: needs at least one value")
        count = math.prod(len(v) for v in sweep.parameters.values())
        if count > limit:
            raise UserError(f"{name}: sweep.parameters: {count:,} variants, over limits.max_variants = {limit:,}")
        keys = list(sweep.parameters)
        width = len(str(count))
        plans = [(f"v{i + 1:0{width}d}", dict(zip(keys, combo)))
                 for i, combo in enumerate(itertools.product(*sweep.parameters.values()))]
    else:
        if not sweep.variants:
            raise UserError(f"{name}: sweep.variants: no variants (add [[sweep.variants]] tables)")
        if len(sweep.variants) > limit:
            raise UserError(f"{name}: sweep.variants: {len(sweep.variants):,} variants, over "
                            f"limits.max_variants = {limit:,}")
        plans = [(safe_name(v.name, f"v{i + 1}"), dict(v.set)) for i, v in enumerate(sweep.variants)]
        names = [n for n, _ in plans]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise UserError(f"{name}: sweep.variants: two variants are named {dup!r}")
    out = []
    for vname, overrides in plans:
        data = copy.deepcopy(loaded.data)
        data.pop("sweep", None)
        for dotted, value in overrides.items():
            if dotted.split(".")[0] == "sweep":
                raise UserError(f"{name}: sweep: a variant cannot change the sweep itself ({dotted})")
            _set(data, dotted, value)
        spec = validate(data, name, loaded.source, loaded.folder,
                        prefix=f"sweep variant {vname} ({_label(overrides)}): ")
        out.append(SweepVariant(vname, _label(overrides), overrides, spec))
    return out


def _get(report: dict[str, Any], dotted: str) -> Any:
    cur: Any = report
    for p in dotted.split("."):
        if not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur


def summary_rows(variants: list[SweepVariant], reports: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for v in variants:
        row: dict[str, Any] = {"variant": v.name, "changes": v.label}
        for col, path in METRICS:
            value = _get(reports[v.name], path)
            if col == "area_m2" and value is not None:
                value = value / 1e6
            row[col] = value
        rows.append(row)
    return rows


def summary_csv(rows: list[dict[str, Any]]) -> bytes:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buf.getvalue().encode()


def _bars(rows: list[dict[str, Any]], col: str) -> str:
    """A horizontal bar chart of one metric as inline SVG (empty string when no variant has it)."""
    values = [r[col] for r in rows]
    if all(v is None for v in values):
        return ""
    top = max(abs(v) for v in values if v is not None) or 1.0
    bar_h, label_w, plot_w = 18, 70, 300
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{label_w + plot_w + 80}" '
             f'height="{bar_h * len(rows) + 8}" role="img" aria-label="{col}">']
    for i, (r, v) in enumerate(zip(rows, values)):
        y = 4 + i * bar_h
        parts.append(f'<text x="0" y="{y + 13}" font-size="12">{r["variant"]}</text>')
        if v is not None:
            w = plot_w * abs(v) / top
            parts.append(f'<rect x="{label_w}" y="{y + 2}" width="{w:.1f}" height="{bar_h - 4}" fill="#4a6fa5"/>')
            parts.append(f'<text x="{label_w + w + 4:.1f}" y="{y + 13}" font-size="12">{v:.4g}</text>')
    parts.append("</svg>")
    return "".join(parts)


def summary_html(project: str, rows: list[dict[str, Any]]) -> bytes:
    from importlib.resources import files

    import jinja2

    env = jinja2.Environment(autoescape=True, keep_trailing_newline=True, undefined=jinja2.StrictUndefined)
    template = env.from_string(files("occa_build.templates").joinpath("sweep.html.j2").read_text())
    charts = [(col, jinja2.utils.markupsafe.Markup(_bars(rows, col))) for col, _ in METRICS]
    return template.render(project=project, rows=rows, columns=list(rows[0]),
                           charts=[(c, svg) for c, svg in charts if svg]).encode()

"""`snc report RUN_DIR`: one self-contained HTML page of a run.

The page holds the run's identity (name, seed, scenario, versions), a timing table of
every stage (status, seconds, hash, files, size), each stage's key metrics and figures
(the PNGs the stage wrote, inlined as base64 ``data:`` URIs), the detection results of
``snc train`` (``ml/detection.json``), a sweep summary (``sweep_manifest.json``) when
the folder is a sweep, and the resolved configuration. Every figure under
``<run>/figures/`` appears exactly once; nothing refers outside the page (no links,
scripts, style sheets or remote images), so it opens anywhere, offline.
"""

from __future__ import annotations

import argparse
import base64
import html
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from pipeline.io.atomic import atomic_write_text

__all__ = ["write_report", "render_report", "add_report_parser"]

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:70em;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ddd;padding:.25em .6em;
text-align:left;font-size:.9em}th{background:#f4f4f4}td.num{text-align:right;
font-variant-numeric:tabular-nums}.bar{background:#4a7ab5;height:.8em;display:inline-block}
figure{margin:1em 0}figcaption{font-size:.85em;color:#555}img{max-width:100%}
pre{background:#f8f8f8;padding:.8em;overflow-x:auto;font-size:.85em}
.failed{color:#b00}.muted{color:#777}
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, dict)):
        return json.dumps(value, default=str)[:200]
    return str(value)


def _table(header: list[str], rows: list[list[Any]], numeric: set[int] = frozenset()) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f'<td class="num">{c}</td>' if i in numeric else f"<td>{c}</td>"
        for i, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _figure(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_e(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def _load_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _flat(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(obj, dict):
        return [kv for k, v in obj.items() for kv in _flat(v, f"{prefix}{k}.")]
    return [(prefix[:-1], obj)]


def _timings(stages: dict) -> str:
    total = sum(float(s.get("seconds", 0)) for s in stages.values()) or 1.0
    rows = []
    for name, s in stages.items():
        size = sum(o.get("bytes", 0) for o in s.get("outputs", []))
        sec = float(s.get("seconds", 0))
        status = _e(s.get("status", "?"))
        if s.get("status") == "failed":
            status = f'<span class="failed">{status}: {_e(s.get("error"))}</span>'
        bar = f'<span class="bar" style="width:{max(1, int(200 * sec / total))}px"></span>'
        rows.append([_e(name), status, f"{sec:.3f}", bar, _e(s.get("hash", "")),
                     len(s.get("outputs", [])), f"{size / 1024:.0f} KiB"])
    rows.append(["<b>total</b>", "", f"{total:.3f}", "", "", "", ""])
    return _table(["stage", "status", "seconds", "share", "hash", "files", "size"], rows,
                  {2, 5, 6})


def _detection(detection: dict) -> str:
    parts = []
    for name, m in detection.items():
        parts.append(f"<h3>{_e(name)}: {len(m.get('sensors', []))} sensors</h3>")
        parts.append(_table(["figure", "value"], [
            ["balanced accuracy (held-out scenarios)", _fmt(m.get("balanced_accuracy"))],
            ["chance (1 / classes)", _fmt(m.get("chance_balanced_accuracy"))],
            ["margin over chance", _fmt(m.get("margin_over_chance"))],
            ["accuracy", _fmt(m.get("accuracy"))],
            ["test windows / scenarios", f"{m.get('n_test_windows')} / {m.get('n_test_scenarios')}"],
        ]))
        parts.append(_table(["fault", "precision", "recall", "f1", "support"], [
            [_e(r["fault_kind"]), _fmt(r["precision"]), _fmt(r["recall"]), _fmt(r["f1"]),
             r["support"]] for r in m.get("per_fault", [])], {1, 2, 3, 4}))
    return "".join(parts)


def _sweep(sweep: dict) -> str:
    design = sweep.get("sweep", {})
    rows = [["design", _e(design.get("design"))], ["scenarios", len(sweep.get("scenarios", []))],
            ["finished", _e(sweep.get("n_done"))], ["failed", _e(sweep.get("n_failed"))],
            ["status", _e(sweep.get("status"))], ["seconds", _e(sweep.get("seconds"))],
            ["dataset SHA-256", _e(sweep.get("dataset_sha256"))],
            ["shared cache entries", _e(", ".join(sweep.get("shared_entries", [])))]]
    factors = [[_e(f["name"]), _e(f["key"]),
                _e(", ".join(map(str, f["values"])) if f.get("values") is not None
                   else f"{f['min']} .. {f['max']}")]
               for f in design.get("factors", [])]
    return _table(["", ""], rows) + _table(["factor", "config key", "values"], factors)


def _sweep_scenarios(run: Path) -> str:
    """Per-scenario cost (stage by stage), passages per label and failures of a sweep."""
    records = []
    for path in sorted((run / "scenarios").glob("*/scenario.json")):
        try:
            records.append(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError):
            continue
    parts = []
    if records:
        n = len(records)
        wall = sorted(float(r.get("seconds", 0.0)) for r in records)
        cpu = [float(r["cpu_seconds"]) for r in records if "cpu_seconds" in r]
        stages: dict[str, dict] = {}
        for r in records:
            for name, st in r.get("stages", {}).items():
                d = stages.setdefault(name, {"seconds": 0.0, "computed": 0, "cached": 0})
                d["seconds"] += float(st.get("seconds", 0.0))
                d["computed" if st.get("status") == "computed" else "cached"] += 1
        rows = [["finished scenarios", n],
                ["wall seconds per scenario (mean / median / max)",
                 f"{statistics.fmean(wall):.2f} / {statistics.median(wall):.2f} / {wall[-1]:.2f}"]]
        if cpu:
            # the median is the typical scenario's cost; the mean carries each worker's
            # first scenario (loading the shared stage values, setting up the provider)
            rows.append(["CPU seconds per scenario (mean / median / max)",
                         f"{statistics.fmean(cpu):.2f} / {statistics.median(cpu):.2f} / {max(cpu):.2f}"])
        parts.append(_table(["", ""], rows))
        parts.append(_table(["stage", "computed", "cached", "mean seconds per scenario"],
                            [[_e(k), v["computed"], v["cached"], f"{v['seconds'] / n:.3f}"]
                             for k, v in _in_pipeline_order(stages).items()], {1, 2, 3}))
    labels = run / "sensors" / "labels.parquet"
    if labels.is_file():
        import pyarrow.parquet as pq

        kinds = pq.read_table(labels, columns=["fault_kind"]).column("fault_kind").to_pylist()
        counts = {k: kinds.count(k) for k in sorted(set(kinds))}
        parts.append(_table(["label", "passages"], [[_e(k), v] for k, v in counts.items()], {1}))
    failures = _load_json(run / "failures.json")
    if isinstance(failures, list) and failures:
        parts.append(_table(["failed scenario", "stage", "error"],
                            [[_e(f.get("scenario_id")), _e(f.get("stage")), _e(f.get("error"))]
                             for f in failures[:20]]))
    return "".join(parts)


def _in_pipeline_order(stages: dict) -> dict:
    """The manifest's stages (stored by name) in the pipeline's order, others after."""
    from pipeline.runner.registry import DEFAULT_TARGETS

    rank = {n: i for i, n in enumerate(DEFAULT_TARGETS)}
    return dict(sorted(stages.items(), key=lambda kv: (rank.get(kv[0], len(rank)), kv[0])))


def render_report(run_dir: str | Path) -> str:
    """The report page of ``run_dir`` as HTML text (see the module docstring)."""
    run = Path(run_dir)
    if not run.is_dir():
        raise ValueError(f"run_dir must be an existing directory, got {str(run)!r}")
    manifest = _load_json(run / "manifest.json")
    sweep = _load_json(run / "sweep_manifest.json")
    detection = _load_json(run / "ml" / "detection.json")
    if not (manifest or sweep or detection):
        raise ValueError(f"run_dir has no manifest.json, sweep_manifest.json or "
                         f"ml/detection.json: {str(run)!r}")
    stages = _in_pipeline_order(manifest.get("stages", {}))
    figures = sorted((run / "figures").glob("*.png"))
    owner: dict[str, str] = {}
    for name, s in stages.items():
        for o in s.get("outputs", []):
            owner[o["path"]] = name
    if detection:
        owner.setdefault("figures/detection_confusion.png", "detection")
    title = manifest.get("config", {}).get("run", {}).get("name") or sweep.get(
        "sweep", {}).get("name") or run.name
    out = [f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>snc report: {_e(title)}"
           f"</title><style>{_CSS}</style></head><body>",
           f"<h1>snc-pipeline report: {_e(title)}</h1>"]
    versions = manifest.get("versions") or sweep.get("versions") or {}
    out.append(_table(["", ""], [
        ["run directory", _e(run.resolve())], ["config", _e(manifest.get("config_file", "-"))],
        ["seed", _e(manifest.get("seed", "-"))], ["scenario", _e(manifest.get("scenario_id", "-"))],
        ["updated", _e(manifest.get("updated_utc", "-"))],
        ["report written", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())],
        ["versions", _e(", ".join(f"{k} {v}" for k, v in versions.items()))]]))
    if stages:
        out.append("<h2>Timings</h2>" + _timings(stages))
    if sweep:
        out.append("<h2>Sweep</h2>" + _sweep(sweep) + _sweep_scenarios(run))
    placed: set[Path] = set()
    for name, s in stages.items():
        out.append(f"<h2>Stage: {_e(name)}</h2>")
        metrics = s.get("metrics", {})
        if metrics:
            out.append(_table(["key figure", "value"],
                              [[_e(k), _e(_fmt(v))] for k, v in sorted(metrics.items())]))
        for fig in figures:
            if owner.get(f"figures/{fig.name}") == name:
                out.append(_figure(fig, f"{name}: {fig.name}"))
                placed.add(fig)
    if detection:
        out.append("<h2>Fault detection (baseline)</h2>" + _detection(detection))
        for fig in figures:
            if owner.get(f"figures/{fig.name}") == "detection" and fig not in placed:
                out.append(_figure(fig, f"detection: {fig.name}"))
                placed.add(fig)
    rest = [f for f in figures if f not in placed]
    if rest:
        out.append("<h2>Other figures</h2>" + "".join(_figure(f, f.name) for f in rest))
    if manifest.get("config"):
        lines = [f"{k} = {json.dumps(v, default=str)}" for k, v in _flat(manifest["config"])]
        out.append("<h2>Configuration</h2><pre>" + _e("\n".join(lines)) + "</pre>")
    out.append("</body></html>\n")
    return "".join(out)


def write_report(run_dir: str | Path) -> Path:
    """Write ``<run_dir>/report.html`` atomically and return its path."""
    path = Path(run_dir) / "report.html"
    atomic_write_text(path, render_report(run_dir), fsync=False)
    return path


def add_report_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``snc report RUN_DIR`` (func returns the exit status: 0, or 2 bad input)."""
    p = subparsers.add_parser("report", help="write RUN_DIR/report.html (self-contained)")
    p.add_argument("run_dir", help="run directory (or sweep folder)")
    p.set_defaults(func=run_report)
    return p


def run_report(args: argparse.Namespace, stderr=None) -> int:
    """``snc report``: exit 0 on success, 2 on bad input."""
    stderr = stderr or sys.stderr
    try:
        path = write_report(args.run_dir)
    except ValueError as err:
        print(f"snc report: error: {err}", file=stderr)
        return 2
    print(f"wrote {path}", file=stderr)
    return 0

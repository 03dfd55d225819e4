"""Outputs of `identify`: identified_model.yaml, report.json, report.md and figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..config import ChainConfig
from ..data import ExperimentSet
from ..plotting.compare import compare_series, plot_compare
from ..plotting.identification import plot_residual_series, plot_runs
from ..residuals import fit_percent
from .model_yaml import model_document, write_model_yaml
from .uncertainty import strongest_correlations

if TYPE_CHECKING:
    from .fitting import IdentificationResult


def parameter_table(res: "IdentificationResult") -> list[dict]:
    se = res.uncertainty["standard_error"]
    rows = []
    for p in res.structure.parameters:
        rows.append({"name": p.name, "value": p.value, "unit": p.unit, "free": p.free,
                     "standard_error": se.get(p.name) if p.free else None,
                     "relative_error": (se[p.name] / abs(p.value)) if p.free and p.value else None})
    return rows


#: most runs (or shooting segments) drawn one panel each in a figure
MAX_PANELS = 12


def run_table(res: "IdentificationResult") -> tuple[list[dict], list[dict]]:
    """Per-run F_cr and fit % (NRMSE, per link), and the per-run series for figures."""
    series = res.problem.per_run(res.fit.z)
    rows = []
    for s in series:
        fit = fit_percent(s["psi_meas"], s["psi_model"])
        rows.append({"name": s["name"], "fcr": s["fcr"], "fit_percent": [float(f) for f in fit],
                     "samples": int(s["t"].size), "x0": [float(x) for x in s["x0"]]})
    return rows, series


def identification_json(res: "IdentificationResult") -> dict:
    runs, _ = run_table(res)
    model_names = [p.name for p in res.structure.free]
    return {
        "fcr": res.fcr,
        "optimizer": {"method": res.fit.method, "evaluations": round(res.fit.evaluations, 6), "seconds": res.fit.seconds,
                      "iterations": res.fit.iterations, "message": res.fit.message},
        "gauge": res.structure.gauge,
        "effects": [t.to_json() for t in res.structure.terms],
        "parameters": parameter_table(res),
        "runs": runs,
        "uncertainty": {
            "condition_number": res.uncertainty["condition_number"],
            "undetermined_directions": res.uncertainty["undetermined_directions"],
            "strong_correlations": strongest_correlations(res.uncertainty, model_names),
            "residual_variance_rad2": res.uncertainty["residual_variance_rad2"],
            "note": "standard errors assume white residuals; correlated residuals make them optimistic",
        },
        "history": res.fit.history,
        "notes": res.notes,
        **({"multistart": res.multistart} if getattr(res, "multistart", None) else {}),
        "shooting": None if res.plan is None else res.plan.to_json(),
        "start": res.data_start,
    }


def markdown_parameters(rows: list[dict]) -> str:
    lines = ["| parameter | value | unit | std. error | rel. |", "| --- | ---: | --- | ---: | ---: |"]
    for r in rows:
        se = "fixed" if not r["free"] else f"{r['standard_error']:.3g}"
        rel = "" if r["relative_error"] is None else f"{100 * r['relative_error']:.2g} %"
        lines.append(f"| {r['name']} | {r['value']:.6g} | {r['unit']} | {se} | {rel} |")
    return "\n".join(lines)


def write_identification_outputs(res: "IdentificationResult", cfg: ChainConfig, data: ExperimentSet, out: Path) -> dict:
    doc = identification_json(res)
    _, series = run_table(res)
    model = model_document(res.structure, res.values, cfg, f"{cfg.name}-identified", res.x0s[0],
                           f"identified on {data.folder}")
    write_model_yaml(out / "identified_model.yaml", model)
    shown = series[:MAX_PANELS]
    more = "" if len(series) <= MAX_PANELS else f" (first {MAX_PANELS} of {len(series)} runs/segments)"
    plot_runs(shown, out / "model_vs_data.png", "identified model against the data" + more)
    plot_residual_series(shown, out / "residuals.png", "residuals (model - data)" + more)
    compare = plot_compare(compare_series(res.problem, res.fit.z), out / "compare.png",
                           "identified model (lines) against the data (dots), and the input")
    doc["files"] = ["identified_model.yaml", "model_vs_data.png", "residuals.png", "report.md"] + [p.name for p in compare]
    (out / "report.json").write_text(json.dumps(doc, indent=2))
    md = [f"# Identification of `{cfg.name}` on `{data.folder}`", "",
          f"F_cr = **{res.fcr:.4e} rad²** (mean square angle deviation per sample and link), "
          f"{res.fit.method}, {res.fit.evaluations:.0f} whole-data simulations, {res.fit.seconds:.1f} s.", ""]
    md += [f"- {n}" for n in res.notes] + ["", "## Parameters (SI)", "", markdown_parameters(doc["parameters"]), ""]
    if doc["uncertainty"]["undetermined_directions"]:
        md += ["Directions the data do not determine:", ""]
        md += [f"- {d['direction']} (singular value ratio {d['singular_value_ratio']:.1e})"
               for d in doc["uncertainty"]["undetermined_directions"]] + [""]
    if doc["uncertainty"]["strong_correlations"]:
        md += ["Strongly correlated pairs (|r| >= 0.95): " + ", ".join(
            f"{c['a']}–{c['b']} ({c['correlation']:+.3f})" for c in doc["uncertainty"]["strong_correlations"][:10]), ""]
    md += ["## Runs", "", "| run | F_cr [rad²] | fit % per link |", "| --- | ---: | --- |"]
    md += [f"| {r['name']} | {r['fcr']:.3e} | {', '.join(f'{f:.1f}' for f in r['fit_percent'])} |" for r in doc["runs"]]
    md += [""] + [f"![compare]({p.name})" for p in compare]
    md += ["", "![model vs data](model_vs_data.png)", "", "![residuals](residuals.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    return doc

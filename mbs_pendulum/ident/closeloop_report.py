"""Outputs of `close-loop`: report.json (the contract), report.md, figures, the final model YAML."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from analytic.joint_torque import generalized_forces

from ..config import ChainConfig
from ..data import ExperimentSet
from ..plotting.compare import compare_series, plot_compare
from ..plotting.identification import plot_decay, plot_discovered_term, plot_residual_series
from ..plotting.residuals import plot_state_bins, plot_whiteness
from ..residuals import run_diagnostics
from ..residuals.signals import on_uniform_grid
from .closeloop import CloseLoopResult
from .model_yaml import model_document, write_model_yaml
from .report import MAX_PANELS, markdown_parameters, parameter_table, run_table


def write_closeloop_outputs(res: CloseLoopResult, cfg: ChainConfig, data: ExperimentSet, out: Path,
                            extra: dict | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    base_runs, base_series = run_table(res.base)
    final_runs, final_series = run_table(res.final)
    pick = next((k for k, s in enumerate(res.base.problem.runs) if s.kind == "decaying"), 0)
    plot_decay(base_series[pick], final_series[pick], out / "fig5_decay.png")
    plot_residual_series(base_series[:MAX_PANELS], out / "residuals_before.png", "residuals of the base model")
    plot_residual_series(final_series[:MAX_PANELS], out / "residuals_after.png", "residuals of the final model")
    compare = plot_compare(compare_series(res.final.problem, res.final.fit.z), out / "compare.png",
                           "final model (lines) against the data (dots), and the input")
    # diagnostics of the base model on the run that points best at the effect
    run = res.base.problem.runs[pick]
    s = base_series[pick]
    dt = float(np.median(np.diff(run.t)))
    omega = np.gradient(s["psi_model"], dt, axis=0)
    period = 1.0 / run.frequency_hz if run.frequency_hz and run.u is not None else None
    model = res.base.structure.model_for(res.base.values, run)
    if run.tau is not None:  # jittered times: the diagnostics need equal steps
        tu, meas, sim = on_uniform_grid(run.t, s["psi_meas"], s["psi_model"])
        omega = np.gradient(sim, float(tu[1] - tu[0]), axis=0)
        torque = generalized_forces(model.forcing.joint_torques(tu))
        diag = run_diagnostics(tu, meas, sim, omega, None, torque, model, None)
    else:
        torque = None if run.u is None else np.array([model.forcing.value(tk) for tk in run.t])
        diag = run_diagnostics(run.t, s["psi_meas"], s["psi_model"], omega, run.u, torque, model, period)
    plot_whiteness(diag, out / "whiteness_before.png")
    plot_state_bins(diag, out / "state_bins_before.png")
    ranked = res.rounds[0]["ranked"] if res.rounds else []
    discovered = _discovered_terms(res, data, out)
    doc = {
        "verdict": res.verdict,
        "effect_added": [discovered.get(t, t.to_json()) for t in res.accepted],
        "fcr_before": res.base.fcr,
        "fcr_after": res.final.fcr,
        "noise_floor_estimate": res.noise_floor,
        "noise_floor_with_unknowns": res.floor_with_unknowns,
        "input_noise_floor": res.input_noise_floor,
        "torque_noise_sigma_nm": res.torque_noise_sigma_nm or None,
        "input": data.input_description,
        "fcr_after_over_floor": res.final.fcr / res.noise_floor if res.noise_floor > 0 else None,
        "effects_ranked": ranked,
        "partial_effects": [t.to_json() for t in res.partial],
        "localisation": res.localisation,
        "parameters_before": parameter_table(res.base),
        "parameters_after": parameter_table(res.final),
        "runs_before": base_runs,
        "runs_after": final_runs,
        "fit_percent_before": {r["name"]: r["fit_percent"] for r in base_runs},
        "fit_percent_after": {r["name"]: r["fit_percent"] for r in final_runs},
        "rounds": res.rounds,
        "seconds": res.seconds,
        "shooting": None if res.plan is None else res.plan.to_json(),
        "validation": {"protocol": f"{res.validation_protocol}; state fitted to the first ic_window_s of "
                                   "each window, the next horizon scored",
                       "heldout_rms_before": res.heldout_before, "heldout_rms_after": res.heldout_after},
        "notes": res.base.notes,
        "diagnostics_base": {
            "run": run.name,
            "whiteness": [link["whiteness"] for link in diag["links"]],
            "dominant_state_dependence": diag["state_bins"]["dominant"],
            "equation_error": None if diag["equation_error"] is None else {
                k: diag["equation_error"][k] for k in ("rms_nm", "noise_rms_nm", "rms_over_noise")},
        },
    }
    if extra:
        doc.update(extra)
    model = model_document(res.final.structure, res.final.values, cfg, f"{cfg.name}-closed-loop", res.final.x0s[0],
                           f"close-loop on {data.folder}: {res.verdict}")
    write_model_yaml(out / "final_model.yaml", model)
    write_model_yaml(out / "base_model.yaml", model_document(res.base.structure, res.base.values, cfg,
                                                             f"{cfg.name}-base", res.base.x0s[0]))
    (out / "report.json").write_text(json.dumps(doc, indent=2, default=float))
    md = [f"# close-loop on `{data.folder}`", "",
          f"**verdict: {res.verdict}**; effects added: {res.effects_summary()}", "",
          f"- F_cr before {res.base.fcr:.4e} rad², after {res.final.fcr:.4e} rad², noise floor "
          f"{res.noise_floor:.4e} rad² (after / floor = {res.final.fcr / res.noise_floor:.2f})",
          f"- input: {data.input_description}"]
    if res.input_noise_floor:
        md.append(f"- the recorded torques' noise ({', '.join(f'{x:.3g}' for x in res.torque_noise_sigma_nm)} N m) "
                  f"leaves {res.input_noise_floor:.3e} rad² in a perfect model's angles; with it and the unknowns' "
                  f"share the floor is {res.floor_with_unknowns:.4e} rad² (after / that = "
                  f"{res.final.fcr / res.floor_with_unknowns:.2f})")
    md.append(f"- {res.seconds:.1f} s in all")
    if res.heldout_before is not None:
        md.append(f"- held-out RMS ({res.validation_protocol}, state from its first samples): "
                  f"{res.heldout_before:.4e} rad before, {res.heldout_after:.4e} rad after")
    for r in res.rounds:
        if "chosen" not in r:
            md.append(f"- step: no candidate left (F_cr {r['fcr_before']:.4e} rad²)")
            continue
        md.append(f"- step: {r['chosen']} F_cr {r['fcr_before']:.4e} -> {r['fcr_chosen']:.4e} rad², held-out "
                  f"{_fmt(r.get('heldout_rms_before'))} -> {_fmt(r.get('heldout_rms_after'))} rad: "
                  f"{'kept' if r.get('kept') else 'not kept'}")
        if "discovery" in r:
            props = [c for c in r["discovery"]["candidates"] if c["proposed"]]
            md.append("  - discovery proposed: " + (", ".join(f"{c['expression']} (inclusion {c['inclusion']:.2f})"
                                                            for c in props) or "nothing")
                      + f"; {len(r['discovery']['candidates']) - len(props)} dictionary terms rejected (report.json)")
        for b in r.get("backward", []):
            md.append(f"  - re-tested without {b['term']}: F_cr {b['fcr_without']:.4e} rad², held-out "
                      f"{_fmt(b.get('heldout_rms_without'))} rad: {'removed' if b['dropped'] else 'kept'}")
    for t in res.accepted:
        if t in discovered:
            d = discovered[t]
            md += [f"- discovered term **{d['expression']}** (± {_fmt(d['standard_error_nm'])} N m), held-out RMS "
                   f"{_fmt(d['heldout_rms_before'])} -> {_fmt(d['heldout_rms_after'])} rad", "",
                   f"  ![the residual it removes]({d['figure']})", ""]
    if res.partial:
        md.append(f"- partial improvement by {', '.join(t.label() for t in res.partial)} did not reach the floor: "
                  "not claimed as the missing effect")
    if res.localisation:
        st = res.localisation["state"]
        md.append(f"- residual localised: link {res.localisation['worst_link']} carries "
                  f"{100 * max(res.localisation['link_share']):.0f} % of it; strongest state dependence "
                  f"{st.get('link')} vs {st.get('variable')} (structure {st.get('structure', 0):.2f})")
    md += [f"- {n}" for n in res.base.notes]
    if ranked:
        md += ["", "## Candidate effects (score test at the base fit)", "", "| effect | where | score |",
               "| --- | --- | ---: |"]
        for d in ranked[:12]:
            where = next((f"{k} {d[k]}" for k in ("joint", "link", "channel") if k in d), "")
            md.append(f"| {d['name']} | {where} | {d['score']:.3f} |")
    md += ["", "## Parameters before", "", markdown_parameters(doc["parameters_before"]), "",
           "## Parameters after", "", markdown_parameters(doc["parameters_after"]), "",
           "## Fit % per run (before → after)", "", "| run | before | after |", "| --- | --- | --- |"]
    for b, a in zip(base_runs, final_runs):
        md.append(f"| {b['name']} | {', '.join(f'{x:.1f}' for x in b['fit_percent'])} | "
                  f"{', '.join(f'{x:.1f}' for x in a['fit_percent'])} |")
    md += [""] + [f"![compare]({p.name})" for p in compare]
    md += ["", "![Fig. 5 analogue](fig5_decay.png)", "", "![residuals before](residuals_before.png)", "",
           "![residuals after](residuals_after.png)", "", "Diagnostics of the base model that point at the effect:", "",
           "![whiteness](whiteness_before.png)", "", "![state bins](state_bins_before.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    return doc


def _discovered_terms(res: CloseLoopResult, data: ExperimentSet, out: Path) -> dict:
    """effect_added entries of the discovered terms: readable expression, coefficient and its
    standard error, held-out RMS of the step that added it, and a figure of the weak-form
    residual it removes (``discovered_<term>_<where><index>.png``)."""
    from ..effects import REGISTRY
    from .discovery import DiscoverySettings, weak_regression
    from .problem import prepare_runs

    out_terms: dict = {}
    runs: list | None = None
    st = DiscoverySettings()
    for t in res.accepted:
        effect = REGISTRY[t.name]
        if effect.offered:
            continue
        (c,) = effect.coefficients
        name = effect.parameter_name(c, t.index)
        value = float(res.final.values[name])
        se = res.final.uncertainty.get("standard_error", {}).get(name)
        step = next((r for r in res.rounds if r.get("chosen") == t.to_json() and r.get("kept")), {})
        fig = f"discovered_{effect.feature.key}_{t.key}{t.index}.png"
        runs = runs or prepare_runs(data, None)
        # the residual without the term, and the term's part: the weak form is linear in its coefficient
        y0, cols, _ = weak_regression(res.final.structure.without_term(t), res.final.values, runs, [t], st)
        n = res.final.structure.n
        without, part = -y0.reshape(-1, n), (cols[:, 0] * value).reshape(-1, n)
        plot_discovered_term(without, without + part, -part, t.index, out / fig, effect.expression(t.index, value))
        out_terms[t] = {**t.to_json(), "expression": effect.expression(t.index, value), "coefficient_nm": value,
                        "standard_error_nm": se, "heldout_rms_before": step.get("heldout_rms_before"),
                        "heldout_rms_after": step.get("heldout_rms_after"), "figure": fig}
    return out_terms


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.4e}"


#: the held-out protocols of report.json "holdout": name -> predict() options
HOLDOUT_PROTOCOLS = {"default": {}, "ic_window_0.05": {"ic_window_s": 0.05}}


def write_holdout(out: Path, data: ExperimentSet, held: list[str], drive_timing: str = "estimated") -> dict:
    """Open-loop prediction RMS of the base, final and (if any) published model on the held-out
    runs, under each protocol of HOLDOUT_PROTOCOLS; added to report.json ``holdout`` (the
    default protocol's numbers at its top level, as before) and to report.md."""
    from ..config import build_config, load_config
    from ..prediction import predict
    from ..published import published_config

    models = {"base": load_config(out / "base_model.yaml"), "final": load_config(out / "final_model.yaml")}
    if (Path(data.folder) / "published_model.yaml").is_file():
        models["published"] = build_config(published_config(data.folder, data.links))
    hold: dict = {}
    for key, cfg in models.items():
        per = {name: predict(cfg, data, held, drive_timing=drive_timing, **opts)
               for name, opts in HOLDOUT_PROTOCOLS.items()}
        hold[key] = {"rms_rad": per["default"]["rms_rad"], "runs": per["default"]["runs"],
                     "protocols": {name: {"rms_rad": v["rms_rad"], "protocol": v["protocol"]} for name, v in per.items()}}
    doc = json.loads((out / "report.json").read_text())
    doc["holdout"] = hold
    (out / "report.json").write_text(json.dumps(doc, indent=2, default=float))
    with open(out / "report.md", "a") as fh:
        fh.write("\n## Held-out runs (open-loop prediction, RMS angle error)\n\n| model | "
                 + " | ".join(f"{k} [rad]" for k in HOLDOUT_PROTOCOLS) + " |\n| --- |"
                 + " ---: |" * len(HOLDOUT_PROTOCOLS) + "\n")
        for k, v in hold.items():
            fh.write(f"| {k} | " + " | ".join(f"{v['protocols'][p]['rms_rad']:.4e}" for p in HOLDOUT_PROTOCOLS) + " |\n")
    return hold

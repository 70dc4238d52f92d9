"""A study's results side by side: errors against the reference, costs, a-priori measures, plots.

Error measures (docs/studies.md):
* per component c of a point's motion, the signed relative error 100·(v_c − r_c)/|r_c| in % (the
  paper's Tables 2 and 3); none where the reference component is exactly zero;
* per point and case, the vector errors ‖Δu‖/‖u_ref‖ of the translations and ‖Δφ‖/‖φ_ref‖ of the
  rotations (each in its own unit); a variant's **error** is the largest of them over points and
  cases — the ordinate of the Pareto plot, robust where a single component is near zero.

A transient study compares the points' time histories (the variant's interpolated onto the
reference's step times, np.interp: exact where the grids coincide):
* per component, the **history error** max_t |v_c(t) − r_c(t)| / max_t |r_c(t)| in %, and the
  signed **peak error** 100·(max_t |v_c| − max_t |r_c|)/max_t |r_c|;
* per point, the vector errors max_t ‖Δu(t)‖ / max_t ‖u_ref(t)‖ (translations) and the same for the
  rotations; a variant's **error** is the largest of them.
Its summary also says which modal variant is best (smallest error), its per-run speed-up over the
reference and whether the study's [target] is met, and which a-priori measure tracks the error
(Spearman's rank correlation over the modal variants).

Writes table.md, table.csv, summary.json, pareto.png (error against per-run wall time, log axes,
the Pareto front drawn) and, for a transient study, history_<case>_<point>.png (reference and
variants overlaid). Every file is written atomically.
"""
from __future__ import annotations

import csv
import json
import os

import numpy as np

from core.files import atomic_file
from reference.components import COMPONENTS

__all__ = ["a_priori_tracking", "history_errors", "pareto_front", "summarise", "table_rows", "write_reports"]

UNITS = ("mm", "mm", "mm", "rad", "rad", "rad")
SCALE = (1e3, 1e3, 1e3, 1.0, 1.0, 1.0)


def _errors(values, reference) -> dict:
    v, r = np.asarray(values, float), np.asarray(reference, float)
    comp = [None if r[i] == 0.0 else float(100.0 * (v[i] - r[i]) / abs(r[i])) for i in range(6)]
    def vec(sl):
        n = np.linalg.norm(r[sl])
        return None if n == 0.0 else float(np.linalg.norm(v[sl] - r[sl]) / n)
    return {"signed_percent": comp, "translation": vec(slice(0, 3)), "rotation": vec(slice(3, 6))}


def history_errors(times, values, ref_times, ref_values) -> dict:
    """A history's errors against the reference's (docs/studies.md, "Error measures").

    times (n,), values (n, 6): the variant's history; ref_times (m,), ref_values (m, 6): the
    reference's. The variant is interpolated linearly onto ref_times, which it must cover (to half
    a reference step). Returns history_percent and peak_percent (6 each, None where the reference
    component is zero throughout) and the vector errors translation and rotation (None likewise).
    """
    t, v = np.asarray(times, float), np.asarray(values, float)
    tr, r = np.asarray(ref_times, float), np.asarray(ref_values, float)
    half = 0.5 * float(np.min(np.diff(tr))) if len(tr) > 1 else 0.0
    if t[0] > tr[0] + half or t[-1] < tr[-1] - half:
        raise ValueError(f"the history covers t = {t[0]:g} .. {t[-1]:g} s, the reference {tr[0]:g} .. {tr[-1]:g} s")
    vi = np.column_stack([np.interp(tr, t, v[:, k]) for k in range(6)])
    dev, peak_r, peak_v = np.abs(vi - r).max(axis=0), np.abs(r).max(axis=0), np.abs(vi).max(axis=0)
    hist = [None if peak_r[k] == 0.0 else float(100.0 * dev[k] / peak_r[k]) for k in range(6)]
    peak = [None if peak_r[k] == 0.0 else float(100.0 * (peak_v[k] - peak_r[k]) / peak_r[k]) for k in range(6)]

    def vec(sl):
        n = float(np.linalg.norm(r[:, sl], axis=1).max())
        return None if n == 0.0 else float(np.linalg.norm(vi[:, sl] - r[:, sl], axis=1).max() / n)
    return {"history_percent": hist, "peak_percent": peak, "translation": vec(slice(0, 3)),
            "rotation": vec(slice(3, 6))}


def _largest(e) -> float:
    return max([0.0] + [x for x in (e["translation"], e["rotation"]) if x is not None])


def scene_errors(study, result: dict, reference: dict) -> dict:
    """A scene study's run against the reference run (or a level against the one before).

    markers: history_errors per marker; latch_times: per hinge the signed difference (s) and its
    fraction of the reference's latch time (a hinge that latches in one run only: fraction 1);
    cable_peaks: per cable the signed relative difference of the peak tension; hinge_spread: the
    history error of the spread (max |Δs(t)| / max |s_ref(t)|). ``error``: the largest magnitude of
    all these fractions (the markers' vector errors among them).
    """
    c, r = result["cases"]["scene"], reference["cases"]["scene"]
    out = {"markers": {m: history_errors(c["times"], c["histories"][m], r["times"], r["histories"][m])
                       for m in study.scene_outputs["markers"]}}
    fractions = [_largest(e) for e in out["markers"].values()]
    if "latch_times" in r:
        lt = {}
        for j, tr in r["latch_times"].items():
            tv = c.get("latch_times", {}).get(j)
            if tr is None and tv is None:
                continue
            if tr is None or tv is None:
                lt[j] = {"reference_s": tr, "value_s": tv, "delta_s": None, "fraction": 1.0}
            else:
                lt[j] = {"reference_s": tr, "value_s": tv, "delta_s": tv - tr, "fraction": (tv - tr) / tr}
            fractions.append(abs(lt[j]["fraction"]))
        out["latch_times"] = lt
    if "cable_peaks" in r:
        cp = {n: (None if not pr else (c.get("cable_peaks", {}).get(n, 0.0) - pr) / pr)
              for n, pr in r["cable_peaks"].items()}
        fractions += [abs(x) for x in cp.values() if x is not None]
        out["cable_peaks"] = cp
    if r.get("hinge_spread") is not None and c.get("hinge_spread") is not None:
        one = lambda h: np.column_stack([np.asarray(h, float)] + [np.zeros(len(h))] * 5)   # noqa: E731
        e = history_errors(c["times"], one(c["hinge_spread"]), r["times"], one(r["hinge_spread"]))
        out["hinge_spread"] = None if e["history_percent"][0] is None else e["history_percent"][0] / 100.0
        if out["hinge_spread"] is not None:
            fractions.append(out["hinge_spread"])
    out["error"] = max(fractions, default=0.0)
    return out


def _summarise_scene(study, results: dict, *, wall_s: float, ranks: int) -> dict:
    ref = results["reference"]
    variants = []
    for v in study.variants:
        r = results[v.name]
        entry = {"name": v.name, "kind": "scene", "scene_variant": v.scene_variant, "status": r["status"],
                 "cost": r.get("cost", {}), "a_priori": {}, "from_earlier_run": bool(r.get("from_earlier_run")),
                 "paper_error_percent": None}
        if r["status"] != "ok":
            entry["error_message"] = r.get("error")
            variants.append(entry)
            continue
        try:
            e = scene_errors(study, r, ref)
        except ValueError as exc:
            entry.update({"status": "failed", "error_message": f"{v.name}: {exc}"})
            variants.append(entry)
            continue
        entry.update({"errors": {"scene": e}, "error": e["error"], "error_by_case": {"scene": e["error"]},
                      "run_s_by_case": {"scene": float(r["cost"].get("per_run_s", np.nan))}})
        variants.append(entry)
    ok = [e for e in variants if e["status"] == "ok"]
    front = [e["name"] for e in pareto_front(ok, lambda e: e["cost"].get("per_run_s", np.nan), lambda e: e["error"])]
    rc = ref["cases"]["scene"]
    ref_out = {"latch_times": rc.get("latch_times"), "cable_peaks": rc.get("cable_peaks"),
               "hinge_spread_max_deg": None if rc.get("hinge_spread") is None else float(max(rc["hinge_spread"])),
               "peaks": {m: np.abs(np.asarray(rc["histories"][m], float)).max(axis=0).tolist()
                         for m in study.scene_outputs["markers"]}}
    return {"schema": "nomo-study/1", "study": study.source, "title": study.title, "kind": "scene",
            "scene": study.scene, "points": list(study.scene_outputs["markers"]), "cases": ["scene"],
            "ranks": ranks, "wall_s": wall_s,
            "reference": {"cases": {"scene": ref_out}, "cost": ref.get("cost", {}),
                          "convergence": ref.get("convergence")},
            "variants": variants, "pareto_front": front, "failed": [e["name"] for e in variants if e["status"] != "ok"],
            "a_priori_tracking": None}


def summarise(study, results: dict, *, wall_s: float, ranks: int) -> dict:
    """The machine-readable summary: reference values, each variant's errors and costs, the Pareto front."""
    if study.kind == "scene":
        return _summarise_scene(study, results, wall_s=wall_s, ranks=ranks)
    ref = results["reference"]
    transient = study.kind == "transient"
    variants = []
    for v in study.variants:
        r = results[v.name]
        entry = {"name": v.name, "kind": v.kind, "status": r["status"], "cost": r.get("cost", {}),
                 "a_priori": dict(r.get("a_priori", {})), "from_earlier_run": bool(r.get("from_earlier_run")),
                 "paper_error_percent": v.paper_error}
        if r["status"] != "ok":
            entry["error_message"] = r.get("error")
            variants.append(entry)
            continue
        if "settle" in r:                         # quasi-static runs: how far each still moved at its end
            entry["settle"] = {**r["settle"], "by_case": {case: c.get("settle") for case, c in r["cases"].items()}}
        errs, by_case = {}, {}
        try:
            for case, c in r["cases"].items():
                errs[case] = {}
                rc = ref["cases"][case]
                for p in study.points:
                    errs[case][p] = (history_errors(c["times"], c["histories"][p], rc["times"], rc["histories"][p])
                                     if transient else _errors(c["motions"][p], rc["motions"][p]))
                by_case[case] = max(_largest(e) for e in errs[case].values())
                if "static" in c and "static" in rc:    # a-priori: the mode set's static completeness at the points
                    done = max(_largest(_errors(c["static"][p], rc["static"][p])) for p in study.points)
                    entry["a_priori"]["static_completeness"] = max(done, entry["a_priori"].get("static_completeness", 0))
        except ValueError as exc:
            entry.update({"status": "failed", "error_message": f"{v.name}: {exc}"})
            variants.append(entry)
            continue
        entry["errors"] = errs
        entry["error_by_case"] = by_case            # the largest vector error of each case
        entry["run_s_by_case"] = {case: float(c.get("run_s", np.nan)) for case, c in r["cases"].items()}
        entry["error"] = max(by_case.values())      # ... and of all cases: the Pareto front's ordinate
        variants.append(entry)
    ok = [e for e in variants if e["status"] == "ok"]
    front = [e["name"] for e in pareto_front(ok, lambda e: e["cost"].get("per_run_s", np.nan), lambda e: e["error"])]
    ref_cost = ref.get("cost", {})
    ref_cases = ref["cases"]
    if transient:          # the histories stay in variants/*.json; the summary keeps the reference's peaks
        for e in ok:
            e["speedup"] = _ratio(ref_cost.get("per_run_s"), e["cost"].get("per_run_s"))
        ref_cases = {case: {"motions": c["motions"], "static": c.get("static"),
                            "peaks": {p: np.abs(np.asarray(c["histories"][p], float)).max(axis=0).tolist()
                                      for p in study.points}}
                     for case, c in ref["cases"].items()}
    out = {"schema": "nomo-study/1", "study": study.source, "title": study.title, "kind": study.kind,
           "points": list(study.points), "cases": [os.path.basename(p) for p in study.cases], "ranks": ranks,
           "wall_s": wall_s, "reference": {"cases": ref_cases, "cost": ref_cost},
           "variants": variants, "pareto_front": front,
           "failed": [e["name"] for e in variants if e["status"] != "ok"],
           "a_priori_tracking": a_priori_tracking([e for e in ok if e["kind"] == "modal"])}
    if transient:
        out["best_modal"] = _best_modal(study, ok, ref_cost)
    return out


def _ratio(a, b):
    return float(a) / float(b) if a and b else None


def _best_modal(study, ok, ref_cost) -> dict | None:
    """The modal variant with the smallest error: its per-run speed-up over the reference and its errors,
    against the study's [target] speedup and the paper's Table 3 error for that mode set."""
    modal = [e for e in ok if e["kind"] == "modal"]
    if not modal:
        return None
    best = min(modal, key=lambda e: (e["error"], e["cost"].get("per_run_s", np.inf)))
    hist = [abs(x) for case in best["errors"].values() for e in case.values() for x in e["history_percent"]
            if x is not None]
    peak = [abs(x) for case in best["errors"].values() for e in case.values() for x in e["peak_percent"]
            if x is not None]
    out = {"variant": best["name"], "speedup": best["speedup"], "per_run_s": best["cost"].get("per_run_s"),
           "reference_per_run_s": ref_cost.get("per_run_s"), "error": best["error"],
           "history_error_percent": max(hist, default=None), "peak_error_percent": max(peak, default=None),
           "target_speedup": study.target_speedup, "paper_error_percent": best["paper_error_percent"]}
    out["speedup_met"] = (None if study.target_speedup is None or out["speedup"] is None
                          else out["speedup"] >= study.target_speedup)
    # Against the paper's largest |component error|: the vector error in %, which does not blow up where a
    # component's own peak is small (a per-component history error of a near-zero rotation can pass 100 %).
    out["error_met"] = (None if out["paper_error_percent"] is None
                        else 100.0 * out["error"] <= out["paper_error_percent"])
    return out


#: a-priori measures of a mode set and the sign of their expected rank correlation with its error
A_PRIORI = {"static_completeness": +1, "f_max_hz": -1, "n_modes": -1}


def a_priori_tracking(modal) -> dict:
    """Spearman's rank correlation of each a-priori measure with the error over the modal variants ``modal``.

    {measure: rho} (None where fewer than three variants have it or it does not vary) and ``best``:
    the measure whose correlation has the expected sign (A_PRIORI) and the largest magnitude, or None.
    """
    from scipy.stats import spearmanr

    rho = {}
    for m in A_PRIORI:
        pairs = [(e["a_priori"][m], e["error"]) for e in modal if e["a_priori"].get(m) is not None]
        x = [a for a, _ in pairs]
        y = [b for _, b in pairs]
        rho[m] = (float(spearmanr(x, y)[0]) if len(pairs) >= 3 and len(set(x)) > 1 and len(set(y)) > 1
                  else None)
    signed = {m: A_PRIORI[m] * r for m, r in rho.items() if r is not None and A_PRIORI[m] * r > 0}
    best = max(signed, key=signed.get) if signed else None
    return {"rho": rho, "best": best, "n_variants": len(modal)}


def pareto_front(items, time, error) -> list:
    """The items no other item beats in both ``time(item)`` and ``error(item)`` (smaller is better), by time.

    Items whose time or error is not finite are left out.
    """
    pts = sorted((t, e, i) for i, (t, e) in enumerate((time(x), error(x)) for x in items)
                 if np.isfinite(t) and np.isfinite(e))
    front, best = [], np.inf
    for t, e, i in pts:
        if e < best:
            front.append(items[i])
            best = e
    return front


def _fmt(x, digits=3) -> str:
    if x is None:
        return "—"
    return f"{x:+.{digits}g}" if isinstance(x, float) else str(x)


def _costs(cost: dict, speedup=None, transient=False) -> list:
    size = cost.get("n_dofs", cost.get("n_modes", ""))
    cols = [f"{cost.get('once_s', 0):.3g}", f"{cost.get('per_run_s', 0):.3g}"]
    if transient:
        cols.append("" if speedup is None else f"{speedup:.3g}")
    peak = cost.get("peak_mib")
    return cols + [str(size), str(cost.get("newton_iterations", "")), "" if peak is None else f"{peak:.0f}"]


def _vec(x) -> str:
    return f"{x:.2e}" if x is not None else "—"


def table_rows(summary: dict):
    """(header, rows) of the table: per case and point, the reference values, then each variant's errors and costs.

    Static study: one row per variant, the signed component errors in %. Transient study: two rows
    per variant, the history errors (max deviation over time / reference peak, %) with the vector
    errors and costs, then the signed peak errors (%); the reference's row gives its peaks.
    """
    if summary.get("kind") == "scene":
        return _scene_table_rows(summary)
    transient = summary.get("kind") == "transient"
    cost_head = ["once s", "per run s"] + (["speed-up"] if transient else []) + ["DOFs / modes", "Newton it",
                                                                                  "peak MiB"]
    header = (["case", "point", "model"] + (["measure"] if transient else []) + list(COMPONENTS)
              + ["|Δu|/|u|", "|Δφ|/|φ|"] + cost_head)
    blank = [""] * len(cost_head)
    rows = []
    ref = summary["reference"]
    for case in summary["cases"]:
        for p in summary["points"]:
            rc = ref["cases"][case]
            vals = rc["peaks"][p] if transient else rc["motions"][p]
            label = "reference " + "(" + ", ".join(UNITS) + ")"
            rows.append([case, p, label] + (["peak |value|"] if transient else [])
                        + [f"{s * v:.5g}" for s, v in zip(SCALE, vals)] + ["", ""]
                        + _costs(ref["cost"], transient=transient))
            for e in summary["variants"]:
                cost = e["cost"]
                if e["status"] != "ok":
                    rows.append([case, p, e["name"]] + (["—"] if transient else [])
                                + [f"{e['status']}: " + str(e.get("error_message", ""))[:60]] + [""] * 7
                                + _costs(cost, transient=transient))
                    continue
                err = e["errors"][case][p]
                if not transient:
                    rows.append([case, p, e["name"]] + [_fmt(x, 2) for x in err["signed_percent"]]
                                + [_vec(err["translation"]), _vec(err["rotation"])] + _costs(cost))
                    continue
                rows.append([case, p, e["name"], "max|Δ|/peak %"]
                            + [("—" if x is None else f"{x:.3g}") for x in err["history_percent"]]
                            + [_vec(err["translation"]), _vec(err["rotation"])]
                            + _costs(cost, e.get("speedup"), transient=True))
                rows.append([case, p, e["name"], "peak %"] + [_fmt(x, 2) for x in err["peak_percent"]]
                            + ["", ""] + blank)
    return header, rows


def _scene_table_rows(summary: dict):
    """A scene study's table: one row per run (the reference's levels, then the variants): its errors and costs."""
    header = ["model", "scene variant", "dt s"] + [f"{m} |Δu|/|u|" for m in summary["points"]] \
        + [f"{m} |Δφ|/|φ|" for m in summary["points"]] \
        + ["latch Δt max s", "cable peak max %", "hinge spread %", "error", "once s", "per run s", "modes", "peak MiB"]
    ref = summary["reference"]
    rows = []
    conv = ref.get("convergence") or {}
    for lv in conv.get("levels", []):
        ch = lv["change"]
        rows.append([f"reference level {lv['level']}" + (" (the reference)" if lv["level"] == conv["reference_level"]
                                                         else ""), str(lv["variant"] or ""), f"{lv['dt']:g}"]
                    + [""] * (2 * len(summary["points"]) + 3)
                    + ["" if ch is None else f"change {ch:.2e}", "", f"{lv['per_run_s']:.3g}", "", ""])
    for e in summary["variants"]:
        cost = e["cost"]
        tail = [f"{cost.get('once_s', 0):.3g}", f"{cost.get('per_run_s', 0):.3g}", str(cost.get("n_modes", "")),
                "" if cost.get("peak_mib") is None else f"{cost['peak_mib']:.0f}"]
        if e["status"] != "ok":
            rows.append([e["name"], str(e.get("scene_variant") or ""), f"{e['status']}: "
                         + str(e.get("error_message", ""))[:60]] + [""] * (2 * len(summary["points"]) + 4) + tail)
            continue
        err = e["errors"]["scene"]
        lat = [abs(x["delta_s"]) for x in err.get("latch_times", {}).values() if x["delta_s"] is not None]
        cab = [abs(x) for x in err.get("cable_peaks", {}).values() if x is not None]
        rows.append([e["name"], str(e.get("scene_variant") or ""), f"{cost.get('dt', 0):g}"]
                    + [_vec(err["markers"][m]["translation"]) for m in summary["points"]]
                    + [_vec(err["markers"][m]["rotation"]) for m in summary["points"]]
                    + [f"{max(lat):.3g}" if lat else "—", f"{100 * max(cab):.3g}" if cab else "—",
                       "—" if err.get("hinge_spread") is None else f"{100 * err['hinge_spread']:.3g}",
                       f"{e['error']:.2e}"] + tail)
    return header, rows


def closing_lines(summary: dict) -> list[str]:
    """The study's verdict in words: the best modal variant against the target, which a-priori measure tracks."""
    lines = []
    conv = summary.get("reference", {}).get("convergence")
    if conv:
        last = conv["levels"][-1]
        lines.append(f"Reference: level {conv['reference_level']} of {len(conv['levels'])}, "
                     + (f"converged (its outputs changed by {last['change']:.3g} from the level before, tolerance "
                        f"{conv['tolerance']:g})" if conv["converged"] else
                        f"NOT converged (the last level changed the outputs by {last['change']:.3g}, tolerance "
                        f"{conv['tolerance']:g})"))
    b = summary.get("best_modal")
    if b:
        sp = "—" if b["speedup"] is None else f"{b['speedup']:.3g}x"
        line = (f"Best modal variant: {b['variant']}: {b['per_run_s']:.3g} s per run against the reference's "
                f"{b['reference_per_run_s']:.3g} s, speed-up {sp}")
        if b["target_speedup"] is not None:
            line += (f" (target >= {b['target_speedup']:g}x: " + ("met" if b["speedup_met"] else
                     f"missed by a factor {b['target_speedup'] / b['speedup']:.3g}" if b["speedup"] else "missed")
                     + ")")
        line += (f"; error {100 * b['error']:.3g} % (the largest vector error; per component: history error up "
                 f"to {b['history_error_percent']:.3g} % of the component's peak, peak error up to "
                 f"{b['peak_error_percent']:.3g} %)")
        if b["paper_error_percent"] is not None:
            line += (f"; the paper's Table 3 gives {b['paper_error_percent']:g} % at most for this mode set: "
                     + ("within it" if b["error_met"] else
                        f"larger by a factor {100 * b['error'] / b['paper_error_percent']:.3g}"))
        lines.append(line)
    settled = [e for e in summary.get("variants", []) if e.get("settle")]
    if settled:
        worst = max(settled, key=lambda e: e["settle"]["largest"])
        st = worst["settle"]
        lines.append(f"Quasi-static variants ({len(settled)}: the end state of a load ramp and hold in a scene): every "
                     f"run settled: over the last {st['window']:g} s of each run the points moved by at most "
                     f"{st['largest']:.2g} of their end motion ({worst['name']}; tolerance {st['tolerance']:g})")
    tr = summary.get("a_priori_tracking") or {}
    rho = {m: r for m, r in (tr.get("rho") or {}).items() if r is not None}
    if rho:
        desc = ", ".join(f"{m} {r:+.2f}" for m, r in rho.items())
        lines.append(f"A-priori measures against the error (Spearman rank correlation over {tr['n_variants']} modal "
                     f"variants): {desc}; "
                     + (f"{tr['best']} tracks the error best" if tr["best"] else
                        "none tracks it with the expected sign"))
    return lines


def _markdown(summary: dict) -> str:
    header, rows = table_rows(summary)
    intro = {"scene": "The reference's levels (each with its change from the one before), then each variant's "
                      "errors against the reference: the markers' vector history errors, the largest latch-time "
                      "difference (s), the largest peak cable-tension error (%), the hinge-spread history error (%), "
                      "the run's error (the largest fraction), and its costs: once (the reductions) and per run (the "
                      "simulation) in seconds, the modal coordinates, the peak memory (ru_maxrss, summary.json says "
                      "of what)."}
    lines = [f"# {summary['title']}", "",
             intro[summary["kind"]] if summary.get("kind") in intro else
             ("Reference peaks in mm and rad; per variant the history error (max deviation over time / the "
              "reference's peak, %) and the signed peak error (%) of each component"
              if summary.get("kind") == "transient" else
              "Reference values in mm and rad; each variant's signed error in % of the reference component")
             + ", the vector errors of translations and rotations, and the costs: once (meshing and assembly, or "
             "the reduction) and per run (the solves of all cases, or the simulation), in seconds; Newton "
             "iterations; peak memory (ru_maxrss, summary.json says of what).", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", f"Pareto front (per-run time against the largest vector error): {', '.join(summary['pareto_front'])}"]
    verdict = closing_lines(summary)
    if verdict:
        lines += [""] + verdict
    if summary["failed"]:
        lines.append(f"Failed variants: {', '.join(summary['failed'])} (their errors are in summary.json)")
    return "\n".join(lines) + "\n"


def _pareto_plot(summary: dict, path: str) -> None:
    """One panel per case: each variant's largest vector error in that case against its solve time there."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    ok = [e for e in summary["variants"] if e["status"] == "ok" and e["cost"].get("per_run_s", 0) > 0]
    cases = summary["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(6.5 * len(cases), 4.8), squeeze=False)
    for ax, case in zip(axes[0], cases):
        pts = [(e["run_s_by_case"][case], e["error_by_case"][case], e) for e in ok if e["run_s_by_case"][case] > 0]
        errs = [y for _, y, _ in pts if y > 0]
        # A variant with no error at all (the reference's own model) sits on a floor below the others, "exact".
        floor = min(errs) / 10 if errs else 1e-16
        for k, (t, y, e) in enumerate(sorted(pts, key=lambda p: (p[1], p[0]))):
            yy = y if y > 0 else floor
            ax.scatter(t, yy, color="tab:blue" if e["kind"] == "modal" else "tab:red", marker="o" if y > 0 else "v")
            # Labels alternate above and below their point, so that variants with nearly equal errors stay legible.
            ax.annotate(e["name"] + ("" if y > 0 else " (exact)"), (t, yy), textcoords="offset points",
                        xytext=(5, 5 if k % 2 == 0 else -11), fontsize=7)
        front = [(t, max(y, floor)) for t, y, _ in pareto_front(pts, lambda p: p[0], lambda p: p[1])]
        if len(front) > 1:
            ax.plot(*zip(*front), "k--", lw=1, label="Pareto front")
        if pts:
            ax.set_xscale("log")
            ax.set_yscale("log")
            times = [t for t, _, _ in pts]
            ax.set_xlim(min(times) / 3, max(times) * 3)
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.scatter([], [], color="tab:red", label="nodal")
        ax.scatter([], [], color="tab:blue", label="modal")
        ax.legend(loc="best", fontsize=7)
        ax.set_xlabel("wall time of the solve [s]")
        ax.set_ylabel("largest vector error against the reference")
        ax.set_title(case, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(summary["title"], fontsize=10)
    fig.tight_layout()
    with atomic_file(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def _history_plots(summary: dict, results: dict, out_dir: str) -> list[str]:
    """history_<case>_<point>.png: the six components over time, the reference and every variant overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scenes.study.run import slug

    paths = []
    names = ["reference"] + [e["name"] for e in summary["variants"] if e["status"] == "ok"]
    for case in summary["cases"]:
        for p in summary["points"]:
            fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
            for k, ax in enumerate(axes.flat):
                for n in names:
                    c = results[n]["cases"][case]
                    h = np.asarray(c["histories"][p], float)
                    ref = n == "reference"
                    ax.plot(c["times"], SCALE[k] * h[:, k], color="k" if ref else None, lw=2.0 if ref else 0.8,
                            ls="-" if ref else "--", label=n, zorder=3 if ref else 2)
                ax.set_title(f"{p} {COMPONENTS[k]} [{UNITS[k]}]", fontsize=9)
                ax.grid(True, alpha=0.3)
            for ax in axes[1]:
                ax.set_xlabel("t [s]")
            axes[0, 0].legend(fontsize=6, loc="best")
            fig.suptitle(f"{summary['title']}: {case}", fontsize=10)
            fig.tight_layout()
            path = os.path.join(out_dir, f"history_{slug(os.path.splitext(case)[0])}_{slug(p)}.png")
            with atomic_file(path, suffix=".png") as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)
            paths.append(path)
    return paths


def write_reports(summary: dict, out_dir: str, results: dict | None = None) -> None:
    """table.md, table.csv, summary.json and pareto.png in ``out_dir`` (each written atomically).

    A transient study's ``results`` (run_study's {name: result}, histories included) also give the
    history plots.
    """
    os.makedirs(out_dir, exist_ok=True)
    if summary.get("kind") in ("transient", "scene") and results is not None and summary["points"]:
        summary["history_plots"] = [os.path.basename(p) for p in _history_plots(summary, results, out_dir)]
    with atomic_file(os.path.join(out_dir, "summary.json")) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=2)
    with atomic_file(os.path.join(out_dir, "table.md")) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(_markdown(summary))
    header, rows = table_rows(summary)
    with atomic_file(os.path.join(out_dir, "table.csv")) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
    _pareto_plot(summary, os.path.join(out_dir, "pareto.png"))

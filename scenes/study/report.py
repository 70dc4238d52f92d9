"""A study's results side by side: errors against the reference, costs, a-priori measures, plots.

Error measures (docs/studies.md):
* per component c of a point's motion, the signed relative error 100·(v_c − r_c)/|r_c| in % (the
  paper's Tables 2 and 3); none where the reference component is exactly zero;
* per point and case, the vector errors ‖Δu‖/‖u_ref‖ of the translations and ‖Δφ‖/‖φ_ref‖ of the
  rotations (each in its own unit); a variant's **error** is the largest of them over points and
  cases — the ordinate of the Pareto plot, robust where a single component is near zero.

Writes table.md, table.csv, summary.json and pareto.png (error against per-run wall time, log axes,
the Pareto front drawn). Every file is written atomically.
"""
from __future__ import annotations

import csv
import json
import os

import numpy as np

from core.files import atomic_file
from reference.components import COMPONENTS

__all__ = ["pareto_front", "summarise", "table_rows", "write_reports"]

UNITS = ("mm", "mm", "mm", "rad", "rad", "rad")
SCALE = (1e3, 1e3, 1e3, 1.0, 1.0, 1.0)


def _errors(values, reference) -> dict:
    v, r = np.asarray(values, float), np.asarray(reference, float)
    comp = [None if r[i] == 0.0 else float(100.0 * (v[i] - r[i]) / abs(r[i])) for i in range(6)]
    def vec(sl):
        n = np.linalg.norm(r[sl])
        return None if n == 0.0 else float(np.linalg.norm(v[sl] - r[sl]) / n)
    return {"signed_percent": comp, "translation": vec(slice(0, 3)), "rotation": vec(slice(3, 6))}


def summarise(study, results: dict, *, wall_s: float, ranks: int) -> dict:
    """The machine-readable summary: reference values, each variant's errors and costs, the Pareto front."""
    ref = results["reference"]
    variants = []
    for v in study.variants:
        r = results[v.name]
        entry = {"name": v.name, "kind": v.kind, "status": r["status"], "cost": r.get("cost", {}),
                 "a_priori": r.get("a_priori", {}), "from_earlier_run": bool(r.get("from_earlier_run"))}
        if r["status"] != "ok":
            entry["error_message"] = r.get("error")
            variants.append(entry)
            continue
        errs, by_case = {}, {}
        for case, c in r["cases"].items():
            errs[case] = {}
            by_case[case] = 0.0
            for p in study.points:
                e = _errors(c["motions"][p], ref["cases"][case]["motions"][p])
                errs[case][p] = e
                by_case[case] = max([by_case[case]] + [x for x in (e["translation"], e["rotation"]) if x is not None])
        entry["errors"] = errs
        entry["error_by_case"] = by_case            # the largest vector error of each case
        entry["run_s_by_case"] = {case: float(c.get("run_s", np.nan)) for case, c in r["cases"].items()}
        entry["error"] = max(by_case.values())      # ... and of all cases: the Pareto front's ordinate
        variants.append(entry)
    ok = [e for e in variants if e["status"] == "ok"]
    front = [e["name"] for e in pareto_front(ok, lambda e: e["cost"].get("per_run_s", np.nan), lambda e: e["error"])]
    return {"schema": "nomo-study/1", "study": study.source, "title": study.title, "points": list(study.points),
            "cases": [os.path.basename(p) for p in study.cases], "ranks": ranks, "wall_s": wall_s,
            "reference": {"cases": ref["cases"], "cost": ref.get("cost", {})},
            "variants": variants, "pareto_front": front,
            "failed": [e["name"] for e in variants if e["status"] != "ok"]}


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


def table_rows(summary: dict):
    """(header, rows) of the table: per case and point, the reference values, then each variant's errors and costs."""
    header = (["case", "point", "model"] + list(COMPONENTS)
              + ["|Δu|/|u|", "|Δφ|/|φ|", "once s", "per run s", "DOFs / modes"])
    rows = []
    ref = summary["reference"]
    for case in summary["cases"]:
        for p in summary["points"]:
            vals = ref["cases"][case]["motions"][p]
            rows.append([case, p, "reference " + "(" + ", ".join(UNITS) + ")"]
                        + [f"{s * v:.5g}" for s, v in zip(SCALE, vals)] + ["", "",
                        f"{ref['cost'].get('once_s', 0):.3g}", f"{ref['cost'].get('per_run_s', 0):.3g}",
                        str(ref["cost"].get("n_dofs", ""))])
            for e in summary["variants"]:
                cost = e["cost"]
                size = cost.get("n_dofs", cost.get("n_modes", ""))
                if e["status"] != "ok":
                    rows.append([case, p, e["name"], f"{e['status']}: " + str(e.get("error_message", ""))[:60]]
                                + [""] * 7 + ["", "", str(size)])
                    continue
                err = e["errors"][case][p]
                rows.append([case, p, e["name"]] + [_fmt(x, 2) for x in err["signed_percent"]]
                            + [f"{err['translation']:.2e}" if err["translation"] is not None else "—",
                               f"{err['rotation']:.2e}" if err["rotation"] is not None else "—",
                               f"{cost.get('once_s', 0):.3g}", f"{cost.get('per_run_s', 0):.3g}", str(size)])
    return header, rows


def _markdown(summary: dict) -> str:
    header, rows = table_rows(summary)
    lines = [f"# {summary['title']}", "",
             "Reference values in mm and rad; each variant's signed error in % of the reference component, "
             "the vector errors of translations and rotations, and the costs: once (meshing and assembly, or "
             "the reduction) and per run (the solves of all cases), in seconds.", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", f"Pareto front (per-run time against the largest vector error): {', '.join(summary['pareto_front'])}"]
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


def write_reports(summary: dict, out_dir: str) -> None:
    """table.md, table.csv, summary.json and pareto.png in ``out_dir`` (each written atomically)."""
    os.makedirs(out_dir, exist_ok=True)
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

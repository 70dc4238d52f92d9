"""Model F as one call: the paper's step-by-step recipe (section 3.6, Steps 1-6).

1. unit loads p_k: every unit interface load the joints carry (the caller's
   ``loads``, reduction.unit_loads; for the anti-roll bar forces only);
2. eigenmodes with 0 ≤ f ≤ eigen_factor · f_a (default 2 f_a, Step 5), computed in
   growing batches until one lies above the limit; the first elastic frequency
   f₁ comes with them;
3. frequency-response modes at ω₀ = ω₁/2 (Steps 2-3) on one factorisation;
4. orthogonalise: eigenmodes first, frm after (eq. 31-32), dependent vectors
   dropped; every frm gets its ω̄;
5. deselect frm with ω̄ > ω_max = omega_max_factor · ω_a (default 6, the paper's
   argument with Fig. 5), and/or with modal contribution below min_contribution
   (reduction.deselection, Step 6).

For a free body the six rigid modes take part in step 4 (the frm contain rigid
motion, which the Buckens frame must not see) and are returned first as kind
"rigid" when ``rigid`` is true. Every choice is reported in ``steps``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.errors import ConvergenceError, InputError
from reduction.deselection import DEFAULT_DAMPING, deselect_by_contribution, deselect_by_frequency
from reduction.eigenmodes import eigenmodes
from reduction.frm import frequency_response_modes
from reduction.modeset import Dropped, ModeSet
from reduction.orthogonalise import orthogonalise


@dataclass(frozen=True)
class Step:
    """One step of the recipe: what it did, with counts and frequencies (Hz)."""

    name: str
    detail: dict

    def line(self) -> str:
        """One report line: "name: key = value, ..." (floats to 5 digits, long lists shortened)."""
        return f"{self.name}: " + ", ".join(f"{k} = {_short(v)}" for k, v in self.detail.items())


@dataclass(frozen=True)
class RecipeResult:
    """Model F's mode set, the steps of the recipe and the vectors dropped on the way."""

    modes: ModeSet
    steps: tuple[Step, ...]
    dropped: tuple[Dropped, ...] = field(default=())

    def report(self) -> str:
        """The steps, one line each."""
        return "\n".join(s.line() for s in self.steps)


def _short(v):
    if isinstance(v, float):
        return f"{v:.5g}"
    if isinstance(v, (list, tuple)) and len(v) > 8:
        return f"[{', '.join(map(str, (_short(x) for x in v[:4])))}, ... {len(v)} in all]"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(str(_short(x)) for x in v) + "]"
    return v


def recipe_f(K, M, loads, omega_a_hz: float, *, free: bool = True, coords=None, constraints=(),
             omega0="half-first", eigen_factor: float = 2.0, omega_max_factor: float | None = 6.0,
             min_contribution: float | None = None, damping: float = DEFAULT_DAMPING, rigid: bool = True,
             n_start: int = 10, n_max: int = 200, options: dict | None = None, progress=None) -> RecipeResult:
    """Model F's mode set for the unit loads [(name, Vec)] and the upper frequency of interest f_a (Hz).

    free/coords/constraints: as in reduction.eigenmodes (free bodies need coords; a supported body
    passes its interface supports as constraints). omega_max_factor None: no frequency deselection.
    """
    if not (math.isfinite(omega_a_hz) and omega_a_hz > 0):
        raise InputError(f"recipe F: omega_a_hz = {omega_a_hz!r} must be the upper frequency of interest in Hz (> 0)")
    if not eigen_factor > 0:
        raise InputError(f"recipe F: eigen_factor = {eigen_factor!r} must be positive (the paper: 2)")
    loads = list(loads)
    steps: list[Step] = []
    dropped: list[Dropped] = []
    say = progress or (lambda s: None)
    steps.append(Step("unit loads", {"count": len(loads), "names": [n for n, _ in loads]}))
    say(steps[-1].line())

    f_limit = eigen_factor * omega_a_hz
    n = int(n_start)
    while True:
        em = eigenmodes(K, M, n, free=free, coords=coords, constraints=constraints, rigid=free, options=options,
                        progress=progress)
        f_el = em.of_kind("eigen").frequencies_hz
        if f_el[-1] > f_limit:
            break
        if n >= n_max:
            raise ConvergenceError(f"recipe F: {n} eigenmodes all lie below {eigen_factor}·f_a = {f_limit:.4g} Hz; "
                                   f"raise n_max (now {n_max}) or lower omega_a_hz")
        n = min(2 * n, n_max)
    keep = [i for i, (k, f) in enumerate(zip(em.kinds, em.frequencies_hz)) if k == "rigid" or f <= f_limit]
    n_rigid = sum(k == "rigid" for k in em.kinds)
    em_sel = em.subset(keep)
    first_hz = float(f_el[0])
    steps.append(Step("eigenmodes", {"limit_hz": f_limit, "computed": int(len(f_el)), "selected": len(keep) - n_rigid,
                                     "frequencies_hz": em_sel.of_kind("eigen").frequencies_hz.tolist(),
                                     "first_hz": first_hz, "rigid": n_rigid}))
    say(steps[-1].line())

    fr = frequency_response_modes(K, M, loads, free=free, omega0=omega0, first_hz=first_hz, coords=coords,
                                  constraints=constraints, options=options, eigen_hz=f_el, progress=progress)
    pf = fr.provenance.get("frm", fr.provenance.get("static", fr.provenance.get("inertia_relief", {})))
    moved = (pf.get("resonance") or {}).get("moves", 0)
    steps.append(Step("frequency-response modes", {"count": len(fr), "kind": fr.kinds[0],
                                                   "omega0_hz": pf.get("omega0_hz", 0.0),
                                                   **({"omega0_requested_hz": pf["resonance"]["requested_hz"],
                                                       "resonant_hz": pf["resonance"]["resonant_hz"]} if moved else {}),
                                                   "factorisations": pf.get("factorisations")}))
    say(steps[-1].line())

    ms, d = orthogonalise(em_sel.concat(fr), K, M, progress=progress)
    dropped += d
    part = [f for k, f in zip(ms.kinds, ms.frequencies_hz) if k not in ("rigid", "eigen")]
    steps.append(Step("orthogonalise", {"in": len(em_sel) + len(fr), "kept": len(ms), "dropped": len(d),
                                        "reasons": [f"{x.generator}: {x.reason}" for x in d],
                                        "frm_frequencies_hz": part,
                                        "max_M_error": ms.provenance["orthogonalise"]["max_M_error"],
                                        "max_K_offdiagonal": ms.provenance["orthogonalise"]["max_K_offdiagonal"]}))
    say(steps[-1].line())

    if omega_max_factor is not None:
        f_max = omega_max_factor * omega_a_hz
        ms, d = deselect_by_frequency(ms, f_max)
        dropped += d
        steps.append(Step("deselect by frequency", {"f_max_hz": f_max, "dropped": len(d),
                                                    "dropped_hz": [x.value for x in d], "kept": len(ms)}))
        say(steps[-1].line())
    if min_contribution is not None:
        ms, d = deselect_by_contribution(ms, omega_a_hz, min_contribution=min_contribution, damping=damping)
        dropped += d
        steps.append(Step("deselect by modal contribution", {"min_contribution": min_contribution, "damping": damping,
                                                             "dropped": len(d), "kept": len(ms)}))
        say(steps[-1].line())
    if not rigid:
        ms = ms.subset([i for i, k in enumerate(ms.kinds) if k != "rigid"])
    counts = {k: int(sum(1 for x in ms.kinds if x == k)) for k in dict.fromkeys(ms.kinds)}
    steps.append(Step("result", {"modes": len(ms), **counts,
                                 "max_frequency_hz": float(np.max(ms.frequencies_hz)) if len(ms) else 0.0}))
    say(steps[-1].line())
    prov = {**ms.provenance, "recipe_f": {"omega_a_hz": omega_a_hz, "eigen_factor": eigen_factor,
                                          "omega_max_factor": omega_max_factor, "min_contribution": min_contribution,
                                          "damping": damping, "steps": [s.line() for s in steps]}}
    ms = ModeSet(ms.vectors, ms.kinds, ms.frequencies_hz, ms.generators, ms.normalisation, prov)
    return RecipeResult(ms, tuple(steps), tuple(dropped))

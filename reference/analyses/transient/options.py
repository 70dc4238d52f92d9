"""The transient options: the [analysis] table parsed and validated into :class:`Settings`.

Everything is checked before any work (no mesh, no matrix): errors name the key, the value and
the fix. Defaults in OPTIONS; the formulation beside these names in docs/transient.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from core.errors import InputError
from reference.algebra.time_schemes import METHODS, Scheme

OPTIONS = {
    "dt": None,                   # s, required
    "t_end": None,                # s, required (rounded up to a whole number of steps)
    "method": "newmark",          # or "generalized-alpha"
    "gamma": 0.5,                 # Newmark γ (average acceleration)
    "beta": 0.25,                 # Newmark β
    "rho_inf": 0.8,               # generalised-α spectral radius at ωΔt → ∞
    "rayleigh": None,             # [alpha (1/s), beta (s)]: C = alpha M + beta K
    "damping_ratio": None,        # ζ at both damping_frequencies: the Rayleigh pair that gives it
    "damping_frequencies": None,  # [f1, f2] Hz
    "initial": "rest",            # or "static": u0 = static solution for the loads at t = 0
    "nonlinear": False,           # true: St. Venant–Kirchhoff internal force, Newton every step
    "newton": "modified",         # tangent factorised at each step's first iteration, kept within the step;
                                  # "keep": kept across steps too; "full": refactorised every iteration
    "refactor_ratio": 0.1,        # modified/keep: refactorise when ‖R_k‖ > ratio · ‖R_{k-1}‖
    "max_iterations": 20,         # Newton iterations per step
    "rtol": 1e-8,                 # ‖R‖ ≤ max(atol, rtol · force scale of the step)
    "atol": 0.0,                  # N
    "field_every": None,          # write u, v to XDMF every N steps (from step 0)
    "field_times": None,          # or at the steps nearest these times (s)
    "field_file": None,           # XDMF path (default: <output>_fields.xdmf next to the result file)
}
INITIAL = ("rest", "static")
NEWTON = ("modified", "keep", "full")


@dataclass(frozen=True)
class Settings:
    """Validated transient options. Times in s; rayleigh = (alpha 1/s, beta s)."""

    scheme: Scheme
    dt: float
    n_steps: int
    rayleigh: tuple[float, float] = (0.0, 0.0)
    initial: str = "rest"
    nonlinear: bool = False
    newton: str = "modified"
    refactor_ratio: float = 0.1
    max_iterations: int = 20
    rtol: float = 1e-8
    atol: float = 0.0
    field_steps: tuple[int, ...] = ()
    field_file: str | None = None
    options: dict = field(default_factory=dict, repr=False)

    @property
    def t_end(self) -> float:
        """End time n_steps · dt (s): the case's t_end rounded up to whole steps."""
        return self.n_steps * self.dt

    @property
    def times(self) -> np.ndarray:
        """The n_steps + 1 step times 0, dt, …, t_end (s)."""
        return self.dt * np.arange(self.n_steps + 1)


def _number(where, key, value, lo=None, strict=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if strict else value >= lo
    if not ok:
        bound = "" if lo is None else f" {'>' if strict else '>='} {lo:g}"
        raise InputError(f"{where} {key} = {value!r}: must be a finite number{bound}")
    return float(value)


def parse_options(raw: dict, source: str = "case") -> Settings:
    """Settings from the [analysis] options; errors name the key, the value and the fix."""
    where = f"{source}: [analysis]"
    for key in raw:
        if isinstance(raw[key], dict):
            raise InputError(f"{where} '{key}' is a table ([analysis.{key}]): transient options go directly in "
                             f"[analysis], e.g. [analysis] type = \"transient\", dt = 1e-3, t_end = 1.0 "
                             f"(--set analysis.dt=...)")
        if key not in OPTIONS:
            raise InputError(f"{where} unknown option '{key}' for transient (options: {', '.join(OPTIONS)})")
    o = {**OPTIONS, **raw}
    for key in ("dt", "t_end"):
        if o[key] is None:
            raise InputError(f"{where} {key} is required for a transient analysis (s), e.g. dt = 1e-3, t_end = 1.0")
    dt = _number(where, "dt", o["dt"], 0.0, strict=True)
    t_end = _number(where, "t_end", o["t_end"], 0.0, strict=True)
    if t_end < dt:
        raise InputError(f"{where} t_end = {t_end!r} s is shorter than one step dt = {dt!r} s; "
                         "give t_end >= dt")
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    if n_steps > 10_000_000:
        raise InputError(f"{where} t_end / dt = {t_end / dt:.3g} steps: more than 1e7; give a larger dt")

    method = o["method"]
    if method not in METHODS:
        raise InputError(f"{where} method = {method!r} is unknown (methods: {', '.join(METHODS)})")
    if method == "newmark":
        if "rho_inf" in raw:
            raise InputError(f"{where} rho_inf is an option of method = \"generalized-alpha\"; "
                             "with Newmark give gamma and beta (or remove rho_inf)")
        try:
            scheme = Scheme.newmark(o["gamma"], o["beta"])
        except InputError as exc:
            raise InputError(f"{where} {exc}") from None
    else:
        for key in ("gamma", "beta"):
            if key in raw:
                raise InputError(f"{where} {key} is an option of method = \"newmark\"; generalised-α derives "
                                 "gamma and beta from rho_inf")
        try:
            scheme = Scheme.generalized_alpha(o["rho_inf"])
        except InputError as exc:
            raise InputError(f"{where} {exc}") from None

    rayleigh = (0.0, 0.0)
    if o["rayleigh"] is not None:
        if o["damping_ratio"] is not None or o["damping_frequencies"] is not None:
            raise InputError(f"{where}: give either rayleigh = [alpha, beta] or damping_ratio with "
                             "damping_frequencies, not both")
        r = o["rayleigh"]
        if not (isinstance(r, list) and len(r) == 2):
            raise InputError(f"{where} rayleigh = {r!r}: give [alpha, beta] (C = alpha M + beta K; alpha in 1/s, "
                             "beta in s), e.g. [0.5, 1e-5]")
        rayleigh = (_number(where, "rayleigh[0] (alpha)", r[0], 0.0), _number(where, "rayleigh[1] (beta)", r[1], 0.0))
    elif o["damping_ratio"] is not None or o["damping_frequencies"] is not None:
        zeta = o["damping_ratio"]
        freqs = o["damping_frequencies"]
        if zeta is None or freqs is None:
            raise InputError(f"{where}: damping_ratio and damping_frequencies go together, e.g. damping_ratio = 0.02, "
                             "damping_frequencies = [5.0, 50.0] (Hz)")
        zeta = _number(where, "damping_ratio", zeta, 0.0)
        if not (isinstance(freqs, list) and len(freqs) == 2):
            raise InputError(f"{where} damping_frequencies = {freqs!r}: give two frequencies [f1, f2] in Hz")
        f1 = _number(where, "damping_frequencies[0]", freqs[0], 0.0, strict=True)
        f2 = _number(where, "damping_frequencies[1]", freqs[1], 0.0, strict=True)
        if f1 == f2:
            raise InputError(f"{where} damping_frequencies = {freqs!r}: the two frequencies must differ")
        rayleigh = rayleigh_from_ratio(zeta, f1, f2)

    if o["initial"] not in INITIAL:
        raise InputError(f"{where} initial = {o['initial']!r}: must be 'rest' (u = v = 0) or 'static' "
                         "(u = the static solution for the loads at t = 0, v = 0)")
    if not isinstance(o["nonlinear"], bool):
        raise InputError(f"{where} nonlinear = {o['nonlinear']!r}: must be true or false")
    if o["newton"] not in NEWTON:
        raise InputError(f"{where} newton = {o['newton']!r}: must be 'modified' (tangent factorised once per step), "
                         "'keep' (kept across steps while Newton converges fast: small motions) or 'full' "
                         "(refactorised every iteration)")
    ratio = _number(where, "refactor_ratio", o["refactor_ratio"], 0.0, strict=True)
    if ratio >= 1.0:
        raise InputError(f"{where} refactor_ratio = {ratio!r}: must be in (0, 1), e.g. 0.1")
    mi = o["max_iterations"]
    if isinstance(mi, bool) or not isinstance(mi, int) or mi < 1:
        raise InputError(f"{where} max_iterations = {mi!r}: must be a whole number >= 1 (default 20)")
    rtol = _number(where, "rtol", o["rtol"], 0.0)
    atol = _number(where, "atol", o["atol"], 0.0)
    if rtol == 0.0 and atol == 0.0:
        raise InputError(f"{where} rtol = 0 and atol = 0: no residual meets that; give rtol (e.g. 1e-8) or atol (N)")

    field_steps: tuple[int, ...] = ()
    if o["field_every"] is not None and o["field_times"] is not None:
        raise InputError(f"{where}: give field_every or field_times, not both")
    if o["field_every"] is not None:
        fe = o["field_every"]
        if isinstance(fe, bool) or not isinstance(fe, int) or fe < 1:
            raise InputError(f"{where} field_every = {fe!r}: must be a whole number of steps >= 1")
        field_steps = tuple(range(0, n_steps + 1, fe))
    elif o["field_times"] is not None:
        ft = o["field_times"]
        if not isinstance(ft, list) or not ft:
            raise InputError(f"{where} field_times = {ft!r}: give a list of times in s, e.g. [0.1, 0.5, 1.0]")
        steps = []
        for t in ft:
            t = _number(where, "field_times entry", t, 0.0)
            if t > n_steps * dt * (1 + 1e-12):
                raise InputError(f"{where} field_times entry {t!r} s is after t_end = {n_steps * dt!r} s")
            steps.append(int(round(t / dt)))
        field_steps = tuple(sorted(set(steps)))
    ff = o["field_file"]
    if ff is not None and not (isinstance(ff, str) and ff.endswith(".xdmf")):
        raise InputError(f"{where} field_file = {ff!r}: give a path ending in .xdmf")
    return Settings(scheme, dt, n_steps, rayleigh, o["initial"], o["nonlinear"], o["newton"], ratio, mi, rtol,
                    atol, field_steps, ff, dict(raw))


def rayleigh_from_ratio(zeta: float, f1: float, f2: float) -> tuple[float, float]:
    """(alpha 1/s, beta s) with ζ(ω) = alpha/(2ω) + beta ω/2 equal to ``zeta`` at f1 and f2 (Hz)."""
    w1, w2 = 2.0 * math.pi * f1, 2.0 * math.pi * f2
    return 2.0 * zeta * w1 * w2 / (w1 + w2), 2.0 * zeta / (w1 + w2)


def scheme_words(s: Settings) -> str:
    """'generalised-α, ρ∞ = 0.9, Δt = 0.02 s' (or Newmark's γ, β): what an instability message names."""
    sc = s.scheme
    if sc.rho_inf is not None:
        return f"generalised-α, ρ∞ = {sc.rho_inf:g}, Δt = {s.dt:g} s"
    return f"Newmark γ = {sc.gamma:g}, β = {sc.beta:g} (no high-frequency dissipation), Δt = {s.dt:g} s"


def stability_fix(s: Settings) -> str:
    """The fix to name for a nonlinear transient that oscillates or fails."""
    if s.scheme.rho_inf is not None and s.scheme.rho_inf > 0.5:
        return (f"lower rho_inf (--set analysis.rho_inf=0.5: more dissipation of the unresolved high frequencies) "
                f"or dt (--set analysis.dt={s.dt / 2:g})")
    if s.scheme.rho_inf is None:
        return ("use method = \"generalized-alpha\" with rho_inf = 0.5 (it dissipates the unresolved high "
                f"frequencies), or a smaller dt (--set analysis.dt={s.dt / 2:g})")
    return f"use a smaller dt (--set analysis.dt={s.dt / 2:g})"

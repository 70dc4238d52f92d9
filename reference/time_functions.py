"""Time functions of loads: a safe arithmetic expression in t (s).

``"1000*sin(2*pi*t)"``, ``"min(t/2, 1)"``, ``"1"``. Parsed once with Python's
ast; only numbers, t, + − * / **, and the functions below are allowed.
"""
from __future__ import annotations

import ast
import functools
import math
from dataclasses import dataclass

from core.errors import InputError

_FUNCS = {"sin": math.sin, "cos": math.cos, "exp": math.exp, "sqrt": math.sqrt, "min": min, "max": max,
          "abs": abs, "tanh": math.tanh}
_CONSTS = {"pi": math.pi}
_OPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd)


@dataclass(frozen=True)
class TimeFunction:
    """A load's time function: a checked expression ``text`` in t (s); calling it with t gives its value."""

    text: str

    @classmethod
    def constant(cls) -> "TimeFunction":
        """The constant 1 (a load without a time function)."""
        return cls("1")

    @classmethod
    def parse(cls, text) -> "TimeFunction":
        """The time function of ``text``: an expression string or a number.

        Only numbers, t, pi, + − * / ** and the allowed functions pass, and the value at t = 0 must be
        finite; otherwise InputError names the expression.
        """
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            text = repr(float(text))
        if not isinstance(text, str):
            raise InputError(f"{text!r} is not an expression in t (e.g. \"1000*sin(2*pi*t)\")")
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise InputError(f"'{text}' is not an expression in t (e.g. \"1000*sin(2*pi*t)\")") from None
        for node in ast.walk(tree):
            if isinstance(node, (ast.Expression, ast.Load, ast.Constant, ast.BinOp, ast.UnaryOp, ast.Call)) or isinstance(node, _OPS):
                if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _FUNCS):
                    raise InputError(f"'{text}': only these functions are allowed: {', '.join(_FUNCS)}")
                continue
            if isinstance(node, ast.Name) and (node.id == "t" or node.id in _CONSTS or node.id in _FUNCS):
                continue
            raise InputError(f"'{text}': '{ast.dump(node)[:40]}' is not allowed (use t, numbers, + - * / **, "
                             f"{', '.join(_FUNCS)}, pi)")
        tf = cls(text)
        value = tf(0.0)
        if not math.isfinite(value):
            raise InputError(f"'{text}' is not finite at t = 0")
        return tf

    def __call__(self, t: float) -> float:
        """The function's value at time ``t`` (s)."""
        return float(eval(_compiled(self.text), {"__builtins__": {}}, {"t": float(t), **_FUNCS, **_CONSTS}))


@functools.lru_cache(maxsize=256)
def _compiled(text: str):
    # Parsed and checked once in TimeFunction.parse; compiled once here (called every time step).
    return compile(text, "<time function>", "eval")

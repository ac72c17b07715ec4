"""One safe expression language for every string a user or a file gives.

Column specs (``NAME=EXPRESSION``), row selections (``--where``) and the model inputs
stored in checkpoints are expressions over named columns: numbers, names, arithmetic
(``+ - * / **``), comparisons (chained ones too), ``and``/``or``/``not`` and a fixed list of
math functions (:data:`FUNCTIONS`). They are parsed with :mod:`ast` and every node is
checked against that whitelist before anything runs: no attribute, no subscript, no call of
anything else, no ``@`` reference — a string can only compute numbers from the columns.

Two back ends evaluate the same parsed tree: over arrays (numpy's functions, elementwise
logic) for tables, and over scalars (:mod:`math`) for the controller's per-sample inputs.

Examples
--------
>>> import numpy as np
>>> e = parse("dni * cos(theta) * (focus > 0.5)")
>>> sorted(e.names)
['dni', 'focus', 'theta']
>>> e.evaluate({"dni": np.array([800.0, 800.0]), "theta": np.array([0.0, 0.0]), "focus": np.array([1.0, 0.0])})
array([800.,   0.])
>>> parse("flow > 0.5 and not focus < 0.5").evaluate({"flow": 1.0, "focus": 1.0}, scalar=True)
True
>>> parse("__import__('os').system('true')")
Traceback (most recent call last):
...
workbench.errors.ConfigError: expression "__import__('os').system('true')": ...is not allowed...
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from workbench.errors import ConfigError, DataError

__all__ = ["FUNCTIONS", "MAX_LENGTH", "Expression", "parse"]

#: The functions an expression may call, each of one argument.
FUNCTIONS = ("abs", "arccos", "arcsin", "arctan", "cos", "exp", "log", "log10", "sin", "sqrt", "tan", "tanh")
#: The longest expression accepted [characters].
MAX_LENGTH = 2000

_SCALAR_FUNCTIONS: dict[str, Callable[[float], float]] = {
    "abs": abs, "arccos": math.acos, "arcsin": math.asin, "arctan": math.atan, "cos": math.cos, "exp": math.exp,
    "log": math.log, "log10": math.log10, "sin": math.sin, "sqrt": math.sqrt, "tan": math.tan, "tanh": math.tanh,
}
_ARRAY_FUNCTIONS: dict[str, Callable[[Any], Any]] = {name: getattr(np, name) for name in FUNCTIONS}
_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_COMPARE: dict[type, Callable[[Any, Any], Any]] = {
    ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge, ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
}

Env = Mapping[str, Any]
Fn = Callable[[Env], Any]


def _and(scalar: bool) -> Callable[[Any, Any], Any]:
    return (lambda a, b: bool(a) and bool(b)) if scalar else np.logical_and


def _or(scalar: bool) -> Callable[[Any, Any], Any]:
    return (lambda a, b: bool(a) or bool(b)) if scalar else np.logical_or


class _Compiler:
    """Turns a checked tree into nested closures for one back end."""

    def __init__(self, text: str, scalar: bool) -> None:
        self.text = text
        self.scalar = scalar
        self.functions = _SCALAR_FUNCTIONS if scalar else _ARRAY_FUNCTIONS

    def reject(self, node: ast.AST) -> ConfigError:
        what = type(node).__name__
        if isinstance(node, ast.Call):
            what = f"a call of {ast.unparse(node.func)!r}"
        return ConfigError(f"expression {self.text!r}: {what} is not allowed (numbers, column names, "
                           f"+ - * / **, comparisons, and/or/not and the functions {list(FUNCTIONS)} only)")

    def build(self, node: ast.AST) -> Fn:  # noqa: C901 - one case per allowed node
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            value = float(node.value)
            return lambda env: value
        if isinstance(node, ast.Name) and node.id not in FUNCTIONS:
            name = node.id
            return lambda env: env[name]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            op, left, right = _BINARY[type(node.op)], self.build(node.left), self.build(node.right)
            return lambda env: op(left(env), right(env))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            inner = self.build(node.operand)
            sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
            return lambda env: sign * inner(env)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            inner = self.build(node.operand)
            negate = (lambda v: not bool(v)) if self.scalar else np.logical_not
            return lambda env: negate(inner(env))
        if isinstance(node, ast.BoolOp):
            combine = _and(self.scalar) if isinstance(node.op, ast.And) else _or(self.scalar)
            parts = [self.build(v) for v in node.values]

            def boolean(env: Env) -> Any:
                out = parts[0](env)
                for part in parts[1:]:
                    out = combine(out, part(env))
                return out

            return boolean
        if isinstance(node, ast.Compare) and all(type(op) in _COMPARE for op in node.ops):
            terms = [self.build(node.left), *(self.build(c) for c in node.comparators)]
            ops = [_COMPARE[type(op)] for op in node.ops]
            both = _and(self.scalar)

            def compare(env: Env) -> Any:
                values = [t(env) for t in terms]
                out = ops[0](values[0], values[1])
                for i, op in enumerate(ops[1:], start=1):
                    out = both(out, op(values[i], values[i + 1]))
                return out

            return compare
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS
                and len(node.args) == 1 and not node.keywords):
            fn, arg = self.functions[node.func.id], self.build(node.args[0])
            return lambda env: fn(arg(env))
        raise self.reject(node)


@dataclass(frozen=True)
class Expression:
    """A checked expression.

    Attributes
    ----------
    text : str
        As given.
    names : frozenset of str
        The column or signal names it reads.
    """

    text: str
    names: frozenset[str]
    _array: Fn = field(repr=False, compare=False)
    _scalar: Fn = field(repr=False, compare=False)

    def evaluate(self, env: Env, scalar: bool = False) -> Any:
        """The value over the arrays (or, with ``scalar``, the numbers) of ``env``.

        Raises
        ------
        DataError
            A name missing from ``env``, or a value that overflows.
        """
        missing = sorted(self.names - set(env))
        if missing:
            raise DataError(f"expression {self.text!r} needs {missing}, not among {sorted(env)}")
        try:
            with np.errstate(all="ignore"):
                return (self._scalar if scalar else self._array)(env)
        except (OverflowError, ZeroDivisionError, ValueError) as exc:
            raise DataError(f"expression {self.text!r}: {exc}") from exc


def parse(text: str) -> Expression:
    """Check ``text`` against the language and compile it for both back ends.

    Raises
    ------
    ConfigError
        Not a string, too long, not valid syntax, or a construct outside the language.
    """
    if not isinstance(text, str):
        raise ConfigError(f"an expression must be a string, got {text!r}")
    if len(text) > MAX_LENGTH:
        raise ConfigError(f"expression of {len(text)} characters is too long (at most {MAX_LENGTH})")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
        array = _Compiler(text, scalar=False).build(tree)
        scalar = _Compiler(text, scalar=True).build(tree)
    except ConfigError:
        raise
    except SyntaxError as exc:
        raise ConfigError(f"expression {text!r} is not valid: {exc.msg}") from exc
    except (RecursionError, MemoryError, ValueError) as exc:
        raise ConfigError(f"expression {text[:60]!r}... cannot be read ({type(exc).__name__})") from exc
    names = frozenset(n.id for n in ast.walk(tree) if isinstance(n, ast.Name)) - set(FUNCTIONS)
    return Expression(text, names, array, scalar)

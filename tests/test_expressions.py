"""The expression language: the same numbers as pandas' evaluator on what both accept, and
nothing else runs — every payload of a file or an option is refused before it is evaluated."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from workbench.errors import ConfigError
from workbench.expressions import parse

FRAME = pd.DataFrame({"a": [1.0, 2.0, -3.0], "b": [0.5, 0.25, 4.0], "focus": [1.0, 0.0, 0.7]})
ENV = {c: FRAME[c].to_numpy() for c in FRAME}


@pytest.mark.parametrize("text", [
    "a*cos(b) + 2**b - a/b", "sqrt(abs(a)) * exp(-b) + log(b)", "(a > 0) & (b < 1)", "a > 0 and focus > 0.5",
    "not a > 0 or b >= 4", "-a + +b", "arctan(a) - tanh(b) + log10(b) + sin(a) * tan(b)",
])
def test_agrees_with_pandas(text):
    if "&" in text:
        with pytest.raises(ConfigError):
            parse(text)  # bit operators are not in the language
        return
    expected = FRAME.eval(text, engine="python").to_numpy()
    np.testing.assert_array_equal(parse(text).evaluate(ENV), expected)


def test_chained_comparisons_and_scalars():
    e = parse("0 < a <= 2")
    np.testing.assert_array_equal(e.evaluate(ENV), [True, True, False])
    assert e.evaluate({"a": 1.0}, scalar=True) is True
    assert parse("cos(0) + 2").evaluate({}, scalar=True) == 3.0


PAYLOADS = [
    "@pd.io.common.os.system('touch /tmp/pwned') + a",
    "__import__('os').system('touch /tmp/pwned')",
    "a.__class__", "a[0]", "(lambda: 1)()", "[x for x in a]", "open('/etc/passwd')", "'text'",
    "eval('1')", "a if b else 1", "a @ b", "a % 2", "a // 2", "a | b", "~a", "f'{a}'", "True + a",
    "cos(a, b)", "cos(x=a)", "cos", "a = 1", "a; b",
]


@pytest.mark.parametrize("text", PAYLOADS)
def test_everything_outside_the_language_is_refused(text, tmp_path):
    with pytest.raises(ConfigError) as exc:
        parse(text)
    assert "expression" in str(exc.value)


def test_overflow_and_missing_names_are_data_errors():
    from workbench.errors import DataError

    with pytest.raises(DataError, match="needs"):
        parse("c * 2").evaluate(ENV)
    with pytest.raises(DataError, match="expression"):
        parse("10.0 ** 400").evaluate({}, scalar=True)
    with pytest.raises(ConfigError, match="too long"):
        parse("a+" * 2000 + "a")

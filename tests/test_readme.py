"""The README's Python example runs as printed and says what it claims."""

import re

import numpy as np

from tests.conftest import ROOT


def test_readme_api_example_runs_and_its_comment_holds():
    text = (ROOT / "README.md").read_text()
    code = re.search(r"## Python API in ten lines\n\n```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    res, out = ns["res"], ns["out"]
    # Eq. (9): the impulse on M is M (V0 - U0); the comment claims Eq. (48) for the latch.
    assert np.allclose(res.impulse, 5000.0 * (res.V0 - np.array([0.2, 0, 0])))
    from docking.io.scenario import builtin

    sc = builtin("paper-example-1")
    nu = sc.contact.relative_velocity[1]
    assert np.allclose(out["latch"]["impulse"], [0, float(sc.main.mass) * nu / 2, 0])

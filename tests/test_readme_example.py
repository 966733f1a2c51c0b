"""The README's optax example runs as written: jax.grad of a wrinkle metric of a drape
with respect to FabricSpec leaves, two optax steps, and the metric goes down."""

import math
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _example(marker: str) -> str:
    text = README.read_text()
    m = re.search(re.escape(f"<!-- README example: {marker} -->") + r"\s*```python\n(.*?)```",
                  text, re.S)
    assert m, f"README example {marker!r} not found"
    return m.group(1)


def test_readme_optax_example_descends():
    ns: dict = {}
    exec(compile(_example("optax"), str(README), "exec"), ns)
    h = ns["history"]
    assert len(h) == 3 and all(math.isfinite(v) and v > 0 for v in h)
    # two Adam steps against the adjoint gradient lower the fold measure
    assert h[-1] < h[0]

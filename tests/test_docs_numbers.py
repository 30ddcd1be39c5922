"""The numbers the docs print (the guide's solver example, the Section V tables) are the ones the code gives.

Each check reads the number from the guide's text (so editing the guide re-runs the check) and
compares it with the computation, rounded as the guide writes it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from minlqg_env import MinLQGParams, mfg

GUIDE = (Path(__file__).resolve().parents[1] / "docs" / "guide.md").read_text(encoding="utf-8")


def _comment_of(code: str) -> str:
    """The comment on the guide's line that starts with ``code``."""
    for line in GUIDE.splitlines():
        if line.startswith(code):
            return line.split("#", 1)[1]
    raise AssertionError(f"docs/guide.md has no line starting with {code!r}")


def _numbers(text: str) -> list[str]:
    return re.findall(r"-?\d+\.\d+", text)


def _same(printed: list[str], values) -> None:
    values = np.ravel(values)
    assert len(printed) == len(values), (printed, values)
    for text, value in zip(printed, values, strict=True):
        decimals = len(text.split(".")[1])
        assert round(float(value), decimals) == float(text), f"the docs print {text}, the code gives {value}"


@pytest.fixture(scope="module")
def paper_equilibrium():
    return mfg.solve_equilibrium(MinLQGParams.paper())


def test_the_guide_s_equilibrium_numbers(paper_equilibrium):
    eq = paper_equilibrium
    _same(_numbers(_comment_of("eq.cdm, eq.residual, eq.method"))[:2], eq.cdm)
    _same(_numbers(_comment_of("eq.mean_path(2.0)"))[:1], eq.mean_path(2.0))
    control, value = _numbers(_comment_of("eq.control(0.5, [[0.3]]), eq.value(0.0, [[0.3]])"))
    _same([control], eq.control(0.5, [[0.3]]))
    _same([value], eq.value(0.0, [[0.3]]))


def test_the_guide_s_choice_map_and_equilibria():
    _same(
        _numbers(_comment_of("mfg.choice_map(params, [[0.5, 0.5]])")),
        mfg.choice_map(MinLQGParams.paper(), [[0.5, 0.5]]),
    )
    printed = _numbers(_comment_of("mfg.find_equilibria(MinLQGParams.paper(Q=25.0))"))
    found = mfg.find_equilibria(MinLQGParams.paper(Q=25.0))
    _same(printed, [e.cdm[0, 0] for e in found])


DOCS = Path(__file__).resolve().parents[1] / "docs"
ROW = re.compile(r"^\| (\d+(?:\.\d+)?) \| (\d+(?:\.\d+)?) \| [^|]+ \| ([\d., ]+) \|", re.M)
SECTION_V = {page: ROW.findall((DOCS / page).read_text(encoding="utf-8")) for page in ("results.md", "model.md")}
CASES = [(page, *row) for page, rows in SECTION_V.items() for row in rows]


def test_the_pages_have_the_section_v_tables():
    games = [("0.1", "1.5"), ("10", "1.5"), ("20", "1.5"), ("20", "3"), ("20", "5")]
    assert [(q, s) for q, s, _ in SECTION_V["results.md"]] == [*games, ("25", "1.5")]
    assert [(q, s) for q, s, _ in SECTION_V["model.md"]] == games


@pytest.mark.parametrize(("page", "Q", "sigma", "printed"), CASES, ids=[f"{p}:Q={q},sigma={s}" for p, q, s, _ in CASES])
def test_the_section_v_numbers_of_the_docs(page, Q, sigma, printed):
    params = MinLQGParams.paper(Q=float(Q), sigma=float(sigma))
    texts = _numbers(printed)
    if len(texts) == 1:
        _same(texts, [mfg.solve_equilibrium(params).cdm[0, 0]])
    else:
        _same(texts, [e.cdm[0, 0] for e in mfg.find_equilibria(params)])

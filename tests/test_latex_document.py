"""The standalone LaTeX document (``docking.latex(standalone=True)``, what
``make docs`` compiles to docs/derivation.pdf) as a reader sees it: every
display states what it defines, no equation number labels two displays, and
the prose carries no ASCII formulas.  Read from the shipped fragments (no
derivation, no TeX engine needed)."""

from __future__ import annotations

import re

import pytest

import docking

ALIGN = re.compile(r"\\begin\{(align\*?)\}\n(.*?)\n\\end\{\1\}", re.S)
#: ``\tag{N}`` (the paper's Eq. N) and ``\tag*{cf.~(N)}`` (a later display under it).
TAG = re.compile(r"\\tag\{([^{}]*)\}")
CF_TAG = re.compile(r"\\tag\*\{cf\.~\(([^{}()]*)\)\}")


@pytest.fixture(scope="module")
def document() -> str:
    return docking.latex(standalone=True)


def display_rows(text: str) -> list[str]:
    """Every row of every display (a row broken over lines counts once per line)."""
    return [row for _, body in ALIGN.findall(text) for row in body.split(" \\\\\n")]


def test_the_document_has_displays(document):
    assert len(display_rows(document)) > 200
    assert TAG.search(document) and CF_TAG.search(document)


def test_no_display_row_lacks_its_left_hand_side(document):
    """ "= Omega_0 + nu_0" alone says nothing: each row names what it defines
    (a continuation line starts "&\\quad", an equation between expressions
    "& lhs = rhs")."""
    bare = [row for row in display_rows(document) if re.match(r"\s*&?\s*=", row)]
    assert not bare, bare[:5]


def test_a_lhs_less_row_is_caught():
    text = "\\begin{align*}\n &= \\boldsymbol{\\Omega}_0 + \\boldsymbol{\\nu}_0\n\\end{align*}"
    assert [r for r in display_rows(text) if re.match(r"\s*&?\s*=", r)]


def test_no_equation_number_labels_two_displays(document):
    """Each paper number is printed once; every other display under it (a
    restatement, or a quantity read out of it) reads "cf. (N)", and N is printed
    somewhere in the document."""
    tags = TAG.findall(document)
    repeated = sorted({t for t in tags if tags.count(t) > 1})
    assert not repeated, repeated
    assert set(CF_TAG.findall(document)) <= set(tags)


def test_the_paper_section_of_an_equation_prints_its_number(document):
    """The issue's cases: (15) was on both epsilon = m/M and m r = mu_r q, (3)
    and (10) on two displays each.  A number is printed in the fragment of the
    paper's section that holds it, on the governing equation when there is one:
    Eq. (16) is the maneuver's angular-momentum equation, which mu_r = m/(1 +
    epsilon) of the contact fragment is read out of."""
    rows = display_rows(document)

    def numbered(tag: str) -> str:
        (row,) = [r for r in rows if f"\\tag{{{tag}}}" in r]
        return row

    assert numbered("15").startswith("\\epsilon &= \\frac{m}{M}")
    mr = [r for r in rows if r.startswith("m\\mathbf{r} &= \\mu_r \\mathbf{q}")]
    assert mr and all("\\tag*{cf.~(15)}" in r for r in mr)
    assert "\\times \\mathbf{F}" in numbered("16")  # N + R x F: the equation itself
    assert numbered("3").startswith("& \\mathbf{v}_0 + \\mathbf{p} \\times")
    assert numbered("10").startswith("\\Delta\\mathbf{H}_0 &=")
    contact = document[: document.index("\\section{Continuous maneuver}")]
    assert "\\tag*{cf.~(16)}" in contact and "\\tag{16}" not in contact


@pytest.mark.parametrize("ascii_formula", ["rate of nu", "q''", "L_k x F_k", " nu0 ", "->"])
def test_prose_has_no_ascii_formulas(document, ascii_formula):
    assert ascii_formula not in document

"""Build docs/derivation.pdf and docs/example2-latch.png (``make docs``).

- ``derivation.pdf``: the standalone document of :func:`docking.io.latex`
  (every shipped fragment), compiled twice with pdflatex.
- ``example2-latch.png``: the Example 2 latch result as exported (the
  ``\\tag{60}`` display of ``generated/latex/examples.tex``, copied verbatim)
  next to the paper's Eq. (60) as printed, rendered with pdflatex and
  pdftoppm and cropped.

Needs pdflatex; pdftoppm (poppler-utils) and Pillow only for the PNG.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

import docking  # noqa: E402

#: The paper's Eq. (60) as printed (the OCR's ``\mathbf{I}_{L}`` line and
#: braces restored; docs/notation.md).
PAPER_60 = r"""\begin{align*}
\mathbf{I}_L &= \left[0,\; m(1+\epsilon)^{-1}(\mu_0/I_T^{\mathrm{c}})(bI - ai)\right] \\
\boldsymbol{\tau}_L &= \left[-(\mu_0/I_T^{\mathrm{c}})
  \{Ii + m(1+\epsilon)^{-1}(b^2 I + a^2 i)\}\right]
\end{align*}"""


#: A fixed date for the PDFs (pdfTeX's /CreationDate, /ModDate, /ID and \\today):
#: rebuilding an unchanged document gives the same bytes.
REPRODUCIBLE = {"SOURCE_DATE_EPOCH": "1704067200", "FORCE_SOURCE_DATE": "1"}


def pdflatex(tex: str, workdir: Path, name: str, runs: int = 1) -> Path:
    (workdir / f"{name}.tex").write_text(tex, encoding="utf-8")
    env = {**os.environ, **REPRODUCIBLE}
    for _ in range(runs):
        out = subprocess.run(
            ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", f"{name}.tex"],
            cwd=workdir, capture_output=True, text=True, env=env,
        )  # fmt: skip
        if out.returncode != 0:
            log = (workdir / f"{name}.log").read_text(errors="replace")
            raise SystemExit(f"pdflatex failed on {name}.tex:\n{log[-2000:]}")
    return workdir / f"{name}.pdf"


def exported_display(tag: str) -> str:
    """The align environment of generated/latex/examples.tex holding \\tag{tag}."""
    text = docking.latex("examples")
    for env in re.findall(r"\\begin\{align\}\n.*?\n\\end\{align\}", text, re.S):
        if f"\\tag{{{tag}}}" in env:
            return (
                env.replace("\\tag{" + tag + "}", "")
                .replace(r" \notag", "")
                .replace(r"\begin{align}", r"\begin{align*}")
                .replace(r"\end{align}", r"\end{align*}")
            )
    raise SystemExit(f"no \\tag{{{tag}}} display in the exported examples")


MARKDOWN = """# The derivation as LaTeX

`docking.latex()` returns the closed forms that `derive` emitted into
`generated/latex/` (see [latex.md](latex.md)); `make docs` compiles the
standalone document to [`derivation.pdf`](derivation.pdf), renders the figure
below and rewrites this page (`docs/render.py`: pdflatex, then pdftoppm).

## Example 2, latching: the export next to the paper's Eq. (60)

![Exported Eq. (60) beside the paper's Eq. (60)](example2-latch.png)

Left, the display numbered (60) in `generated/latex/examples.tex`, as emitted;
right, the paper's Eq. (60) as printed (C. Grubin, *Docking Dynamics for
Rigid-Body Spacecraft*). They agree term by term: the latch impulse on M is
$[0,\\ m(1+\\epsilon)^{-1}(\\mu_0/I_T^{\\mathrm{c}})(bI - ai)]$ and the latch
torque $-(\\mu_0/I_T^{\\mathrm{c}})\\{Ii + m(1+\\epsilon)^{-1}(b^2I + a^2i)\\}$;
the paper writes the torque as the one-component vector $[\\tau_3]$ of its Eq.
(34b), the export as its component. The test suite checks the exported display
against these formulas symbolically (`tests/test_latex.py`).

The same two results as LaTeX source, side by side:

<table>
<tr><th>exported (<code>docking.latex("examples")</code>)</th><th>paper, Eq. (60)</th></tr>
<tr><td>

```latex
@EXPORTED@
```

</td><td>

```latex
@PAPER@
```

</td></tr>
</table>

$I_T^{\\mathrm{c}}$, the moment of inertia of the latched pair about the CMC,
is exported under Eq. (53) with the paper's definition $I^{\\mathrm{c}}(T)$,
$\\delta(T) = 0$:

```latex
@DEFINITION@
```

## The point impact: frictionless, sticking and the planar modes

`contact.tex` ends with the point impact (`derive/impact.py`, issue 21): the
momentum balances of each body with an impulse $\\boldsymbol{\\Pi}$ on m and
$-\\boldsymbol{\\Pi}$ on M at the contact point, the collision matrix
$\\mathbf{K}$ read off them (checked equal to the torque-free $\\mathbf{K}_0$),
and the frictionless and sticking closed forms under Stronge's energetic
restitution. The frictionless normal impulse, as exported:

```latex
@FRICTIONLESS@
```

The planar closed forms of every mode (`derive/impact_planar.py`) follow, each
integrated in normal-impulse space by sympy; slip, then stick reached during
compression, as exported:

```latex
@PLANAR@
```

## The compliant contact's apparent restitution

`contact.tex` then derives the apparent coefficient of restitution of the
clipped Kelvin-Voigt contact (`derive/compliant_restitution.py`, issue 22). One
contact reduced to its normal direction, with the effective mass
$m_{\\mathrm{eff}} = 1/(\\mathbf{n}^T \\mathbf{K} \\mathbf{n})$, is
$m_{\\mathrm{eff}} \\ddot\\delta + c \\dot\\delta + k \\delta = 0$ from
$\\delta(0) = 0$, $\\dot\\delta(0) = v_0$; the clipped force
$\\max(0, k\\delta + c\\dot\\delta)$ lets the bodies go when
$k\\delta + c\\dot\\delta$ returns to zero, while $\\delta$ is still positive, and
$e = -\\dot\\delta(t_s)/v_0$. With $\\zeta = c/(2\\sqrt{k m_{\\mathrm{eff}}})$ each
damping regime is solved and checked (motion, separation, $e$); in all three
$e = \\exp(-\\zeta\\omega_n t_s)$, $\\omega_n t_s = 2G(\\zeta)$ with
$G = \\arccos\\zeta/\\sqrt{1-\\zeta^2}$, $1$, $\\operatorname{arccosh}\\zeta/\\sqrt{\\zeta^2-1}$,
continuous at $\\zeta = 1$ ($e = e^{-2}$), from $e(0) = 1$ down to
$e \\sim 1/(4\\zeta^2)$, strictly decreasing. The over-damped restitution, as
exported:

```latex
@RESTITUTION@
```

`restitution = e` in a compliant scenario inverts it:
`docking.phases.compliant_restitution.damping_ratio_from_restitution(e)` solves
$e(\\zeta) = e$ by safeguarded Newton steps on the emitted
`compliant_restitution` (which also gives $de/d\\zeta$), and
$c = 2\\zeta\\sqrt{k m_{\\mathrm{eff}}}$ with $m_{\\mathrm{eff}}$ at each episode's
onset. For example, $e = 0.5$ is $\\zeta \\approx 0.2553$.

## The mechanism as a spring-damper

`mechanism.tex` (`derive/mechanism.py`, issue 23) replaces the paper's
prescription by an impedance in port axes that tracks it: with
$\\mathbf{K}_t = \\mathbf{C}_p\\,\\mathrm{diag}(k_1, k_2, k_3)\\,\\mathbf{C}_p^T$ and so on,
the force on m at its port point $\\mathbf{p}$ is
$\\mathbf{F} = \\mathbf{K}_t(\\mathbf{s}_{\\mathrm{ref}} - \\mathbf{s})$
${} + \\mathbf{C}_t(\\dot{\\mathbf{s}}_{\\mathrm{ref}} - \\dot{\\mathbf{s}})$
and the couple on m is
$\\mathbf{N} = \\mathbf{K}_r\\boldsymbol{\\theta}$
${} + \\mathbf{C}_r(\\boldsymbol{\\nu}_{\\mathrm{ref}} - \\boldsymbol{\\nu})$,
$\\boldsymbol{\\theta}$ the rotation vector of $\\mathbf{C}_{\\mathrm{ref}}\\mathbf{C}^T$.
$-\\mathbf{F}$ acts on M at the same point $\\mathbf{p}$ and $-\\mathbf{N}$ is a couple
on M: the derivation checks that the four loads have no resultant and no moment
(linear and angular momentum are conserved exactly), that $\\dot{\\mathbf{s}}$ and
$\\boldsymbol{\\nu}$ are the rates of $\\mathbf{s}$ and $\\mathbf{C}$ along the two free
bodies' kinematics, and that the loads' power is
$\\mathbf{F}\\cdot\\dot{\\mathbf{s}} + \\mathbf{N}\\cdot\\boldsymbol{\\nu}$. With no damping
and a constant reference,
$\\tfrac12\\mathbf{e}^T\\mathbf{K}_t\\mathbf{e} + \\tfrac12 k_r|\\boldsymbol{\\theta}|^2$
plus the kinetic energy is then an integral for an isotropic $\\mathbf{K}_r$;
for an anisotropic one $\\mathbf{K}_r\\boldsymbol{\\theta}$ is not the gradient of
$\\tfrac12\\boldsymbol{\\theta}^T\\mathbf{K}_r\\boldsymbol{\\theta}$ at finite angles, and
no such energy is conserved. Each body then follows `compliant_body_rates`. The
prescribed model is the stiff limit (`tests/test_mechanism_core.py`).

Every display in `generated/latex/` is printed from the symbolic derivation and,
in `examples.tex`, checked equal to the derived expression before it is written.
Every display of every fragment is also read back from the text (sympy's LaTeX
parser, `lark` backend; vector rows by `derive/emit/vector_parse.py`, their
scalars by sympy) and compared at random points with the expression it was
printed from (relative difference below 1e-12): `make regenerate-equations`
refuses to write a fragment that fails, and `tests/test_latex.py` checks the
committed files. The governing equations and the intermediates are in the
paper's vector notation (checked against the components assembled from the body
descriptions); only the solutions of the 3x3 systems are in components.
[`derivation.pdf`](derivation.pdf) has @PAGES@ pages.
"""


def page_count(pdf: Path) -> int:
    """Pages of a pdflatex output, from its log."""
    log = pdf.with_suffix(".log").read_text(errors="replace")
    return int(re.findall(r"Output written on \S+ \((\d+) pages?", log)[-1])


def write_markdown(pages: int) -> None:
    text = docking.latex("examples")
    (env60,) = [
        e
        for e in re.findall(r"\\begin\{align\}\n.*?\n\\end\{align\}", text, re.S)
        if "\\tag{60}" in e
    ]
    (defs,) = [
        e
        for e in re.findall(r"\\begin\{align\*\}\n.*?\n\\end\{align\*\}", text, re.S)
        if "I_T^{\\mathrm{c}} &=" in e
    ]
    paper = PAPER_60.removeprefix("\\begin{align*}\n").removesuffix("\n\\end{align*}")
    md = MARKDOWN.replace("@EXPORTED@", env60).replace("@PAPER@", paper)
    md = md.replace("@DEFINITION@", defs).replace("@PAGES@", str(pages))
    contact = docking.latex("contact")
    (frictionless,) = [
        line for line in contact.splitlines() if line.startswith("P_n &= - \\frac{u_n^-")
    ]
    mode = contact.split("\\paragraph{Slip, then stick, reached during compression.}")[1]
    planar = (
        "\\paragraph{Slip, then stick, reached during compression.}"
        + mode.split("\\paragraph{", 1)[0].rstrip()
    )
    md = md.replace("@FRICTIONLESS@", frictionless).replace("@PLANAR@", planar)
    (restitution,) = [
        line
        for line in contact.splitlines()
        if line.startswith("e &= \\exp{\\left(- \\frac{2 \\zeta \\log")
    ]
    md = md.replace("@RESTITUTION@", restitution)
    (DOCS / "derivation.md").write_text(md, encoding="utf-8")
    print("wrote docs/derivation.md")


def figure(workdir: Path) -> None:
    if not shutil.which("pdftoppm"):
        print(
            "docs/render.py: pdftoppm not found (poppler-utils); skipped the PNG", file=sys.stderr
        )
        return
    from PIL import Image, ImageChops

    tex = "\n".join(
        [
            r"\documentclass[11pt]{article}",
            r"\usepackage[paperwidth=19cm,paperheight=7cm,margin=4mm]{geometry}",
            r"\usepackage{amsmath}",
            r"\pagestyle{empty}",
            r"\begin{document}",
            r"\noindent\begin{minipage}[t]{0.49\textwidth}\centering",
            r"\textbf{Exported} (\texttt{docking.latex('examples')}, Eq.~(60))",
            exported_display("60"),
            r"\end{minipage}\hfill\begin{minipage}[t]{0.49\textwidth}\centering",
            r"\textbf{Paper}, Eq.~(60) as printed",
            PAPER_60,
            r"\end{minipage}",
            r"\end{document}",
        ]
    )
    pdf = pdflatex(tex, workdir, "example2-latch")
    subprocess.run(["pdftoppm", "-r", "160", "-png", "-singlefile", str(pdf),
                    str(workdir / "example2-latch")], check=True)  # fmt: skip
    img = Image.open(workdir / "example2-latch.png").convert("RGB")
    bbox = ImageChops.difference(img, Image.new("RGB", img.size, "white")).getbbox()
    if bbox:
        pad = 12
        img = img.crop(
            (
                max(bbox[0] - pad, 0),
                max(bbox[1] - pad, 0),
                min(bbox[2] + pad, img.width),
                min(bbox[3] + pad, img.height),
            )
        )
    img.save(DOCS / "example2-latch.png", optimize=True)
    print("wrote docs/example2-latch.png")


def main() -> int:
    if not shutil.which("pdflatex"):
        print("docs/render.py: no TeX engine (pdflatex) found; nothing built", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        pdf = pdflatex(docking.latex("all", standalone=True), work, "derivation", runs=2)
        shutil.copy(pdf, DOCS / "derivation.pdf")
        pages = page_count(pdf)
        print(f"wrote docs/derivation.pdf ({pages} pages)")
        figure(work)
    write_markdown(pages)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

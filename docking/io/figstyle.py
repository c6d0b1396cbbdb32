"""What every figure of the package shares (matplotlib, Agg backend; imported lazily).

- :func:`subplots`: a figure with constrained layout, so titles, axis labels,
  tick labels and legends placed outside the axes stay inside the figure.
- :func:`fold_offsets`: the power of ten that matplotlib would print as a
  floating "1e-5" beside an axis (where it runs into the axis label or a title)
  is written into the axis label's unit instead, "[$10^{-5}$ rad/s]", and
  additive offsets are not used, so every tick label reads as the value itself.
- :func:`limit_line`: a rated limit drawn as a labelled horizontal line.
"""

from __future__ import annotations

import re
from typing import Any

#: Colour and style of a rated limit (``[limits]``, ``--limit``).
LIMIT_STYLE: dict[str, Any] = {"color": "tab:red", "ls": "-.", "lw": 1.3}


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def subplots(*args: Any, **kwargs: Any):
    """``plt.subplots`` with ``layout="constrained"``."""
    return pyplot().subplots(*args, layout="constrained", **kwargs)


def with_scale(label: str, power: int) -> str:
    """``label`` with the factor 10^power put in its unit: "x [N]" -> "x [$10^{3}$ N]";
    a label without a "[unit]" gets one, "x [$\\times 10^{3}$]"."""
    if power == 0:
        return label
    factor = f"$10^{{{power}}}$"
    i = label.rfind("[")
    if i >= 0 and "]" in label[i:]:
        return f"{label[: i + 1]}{factor} {label[i + 1 :]}"
    return f"{label} [$\\times 10^{{{power}}}$]"


def _power(offset_text: str) -> int:
    """The power of ten of a ScalarFormatter's plain offset text ("1e-5", "1e−5")."""
    m = re.fullmatch(r"1e([-\u2212+]?\d+)", offset_text.strip())
    return 0 if m is None else int(m.group(1).replace("\u2212", "-"))


def _folding_formatter(axis):
    from matplotlib.ticker import ScalarFormatter

    class Folding(ScalarFormatter):
        """A ScalarFormatter that shows no offset text: it writes its power of ten
        into the axis label (set_locs runs before the label is laid out or drawn,
        in constrained layout's pass as in the draw).  With useOffset off, the
        parent's offset text is the bare power, "1e-5"."""

        def __init__(self) -> None:
            super().__init__(useOffset=False, useMathText=False)
            self.base_label = axis.label.get_text()

        def set_locs(self, locs):
            super().set_locs(locs)
            power = _power(ScalarFormatter.get_offset(self))
            axis.label.set_text(with_scale(self.base_label, power))

        def get_offset(self) -> str:
            return ""

    return Folding()


def fold_offsets(fig) -> None:
    """Replace the plain number formatter of every axis in ``fig`` (child axes
    such as a secondary axis included) by one that folds its power of ten into
    the axis label.  Call it once the labels are set."""
    from matplotlib.ticker import ScalarFormatter

    def axes_of(ax):
        yield ax
        for child in getattr(ax, "child_axes", ()):
            yield from axes_of(child)

    for top in fig.axes:
        for ax in axes_of(top):
            for axis in (ax.xaxis, ax.yaxis):
                if type(axis.get_major_formatter()) is ScalarFormatter:
                    axis.set_major_formatter(_folding_formatter(axis))


def limit_line(ax, value: float, label: str) -> None:
    """A rated limit at ``value``: a horizontal line with ``label`` in the legend."""
    ax.axhline(value, label=label, **LIMIT_STYLE)


def save(fig, path, dpi: int = 120) -> None:
    """Fold the offsets, write ``fig`` to ``path`` and close it."""
    fold_offsets(fig)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)


__all__ = ["LIMIT_STYLE", "fold_offsets", "limit_line", "pyplot", "save", "subplots", "with_scale"]

"""One table layer: :class:`Table`, the renderer every quadctl table goes
through, and :func:`compare`, the thesis's step-metric tables.

A :class:`Table` holds a header, rows of raw cells (numbers stay numbers),
optional column units, a title, a caption and notes, and renders them to
Markdown, CSV, LaTeX, HTML and (optionally) pandas.  Step-metric
comparisons, loop reports, tuning results, embedded-code costs and the
reproduction report are all built as Tables, so they all render the same
way.

:func:`compare` builds, from several runs, the tables of the thesis's
chapter 5 (Tables 5.1-5.14: rows = settling time, rise time, overshoot,
steady-state error; columns = controllers or tuning methods) from
:func:`quadctl.stepresponse.stepinfo`.

Examples
--------
>>> tab = Table(["loop", "margin"], [["roll", 61.234]], units=["", "deg"], title="Margins")
>>> print(tab.to_markdown())
**Margins**
<BLANKLINE>
| loop | margin [deg] |
| --- | --- |
| roll | 61.2 |
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _validate as _v
from . import channels as _channels
from .stepresponse import StepInfo, stepinfo
from .stepresponse import _canonical, _check_options, _is_simresult, _pct

__all__ = ["Table", "Tables", "compare", "APPROX_ZERO"]

_NAN = float("nan")

APPROX_ZERO = "≈ 0"
"""What a number below a table's ``approx_zero`` tolerance shows."""

_EMPTY = ("", "—", "-")


def _per_column(value, header, name: str, kinds: str):
    """``value`` as a tuple with one entry per column of ``header``, or a named error."""
    try:
        seq = tuple(value)
    except TypeError:
        raise TypeError(f"{name} must be {kinds}, got {value!r}") from None
    if len(seq) != len(header):
        raise ValueError(f"{name} has {len(seq)} entries but the header has "
                         f"{len(header)} columns")
    return seq


def _check_approx_zero(value, header):
    """``approx_zero`` as None, a float, a tuple (one per column) or a dict (row label -> float)."""
    def tol(v, name):
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(float(v)) and float(v) >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 or None, got {v!r}")
        return float(v)

    if value is None or isinstance(value, (int, float, np.integer, np.floating)):
        return tol(value, "approx_zero")
    if isinstance(value, Mapping):
        return {str(k): tol(v, f"approx_zero[{k!r}]") for k, v in value.items()}
    if isinstance(value, str):
        raise TypeError(f"approx_zero must be a number, a sequence or a mapping, got {value!r}")
    seq = _per_column(value, header, "approx_zero",
                      "a number, a sequence (one per column) or a mapping (row label -> number)")
    return tuple(tol(v, f"approx_zero[{j}]") for j, v in enumerate(seq))


# ---------------------------------------------------------------------------
# Table
# ---------------------------------------------------------------------------


def _raw_cell(value):
    """A cell of :meth:`Table.to_csv` with ``raw=True``: numbers in full, the rest as text."""
    if value is None:
        return "nan"
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _fmt_sig(x: float, sig: int = 3) -> str:
    """`sig` significant digits, fixed-point for 1e-3 <= |x| < 1e5."""
    if x == 0:
        return "0"
    ax = abs(x)
    if 1e-3 <= ax < 1e5:
        digits = max(0, sig - 1 - math.floor(math.log10(ax)))
        s = f"{x:.{digits}f}"
        # rounding may add a digit (9.995 -> 10.00): recompute once
        if len(s.lstrip("-").replace(".", "").lstrip("0")) > sig and digits > 0:
            s = f"{x:.{digits - 1}f}"
        return s
    return f"{x:.{sig - 1}e}"


_LATEX_CHARS = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "φ": r"$\phi$", "θ": r"$\theta$", "ψ": r"$\psi$", "Φ": r"$\Phi$", "°": r"$^\circ$",
    "−": "-", "–": "--",
}


def _latex_escape(s: str) -> str:
    return "".join(_LATEX_CHARS.get(c, c) for c in s)


def _check_fmt(fmt, name: str = "fmt"):
    if fmt is not None and not (isinstance(fmt, str) or callable(fmt)):
        raise TypeError(f"{name} must be None, a format spec string or a callable, got {fmt!r}")


@dataclass(frozen=True)
class Table:
    """A small, immutable table: header, rows, units, title, caption, notes,
    with renderers (Markdown, CSV, LaTeX, HTML, pandas).

    Every table of quadctl is one of these: :func:`compare` builds the
    thesis-style metric tables with it, the loop reports, tuning results,
    embedded-code costs and the reproduction report build theirs with it.

    Parameters
    ----------
    header : sequence of str
        Column headings.
    rows : sequence of sequences
        Table body; every row has ``len(header)`` cells.  A cell is a str
        (shown as is), a number (formatted with `fmt`; NaN shows "n/a"),
        a bool ("True"/"False") or None (empty).
    caption : str, optional
        Caption (rendered under the table in Markdown, as ``\\caption`` in
        LaTeX, as ``<caption>`` in HTML).
    title : str, optional
        Heading shown above the table.
    notes : sequence of str, optional
        Footnotes (e.g. why a cell is "n/a").
    fmt : str, callable or sequence, optional
        How numbers are shown: None (default) for 3 significant digits, a
        format spec such as ``".4g"``, a callable ``float -> str``, or a
        sequence of those, one per column.
    units : sequence of str, optional
        One unit per column (``""`` for none), shown in the headings as
        ``"margin [deg]"``.  Default: no units.
    na_rep : str, optional
        What a NaN cell shows (default ``"n/a"``; e.g. ``"nan"`` for a
        machine-read CSV).
    approx_zero : float, sequence or Mapping, optional
        Tolerance below which a nonzero number is shown as ``"≈ 0"``
        (:data:`APPROX_ZERO`) instead of its digits (``8.95e-282``): one
        float for every number of the table, a sequence with one entry per
        column (``None`` for none), or a mapping from a row's first cell
        (its label) to the tolerance of that row's numbers, for tables whose
        rows are metrics.  Default: none.  The raw value is kept (`rows`,
        `to_pandas`).

    Attributes
    ----------
    header : tuple of str
    rows : tuple of tuples
        Raw cell values (numbers are kept as numbers, for `to_pandas`).
    caption, title : str
    notes : tuple of str
    fmt : str, callable, tuple or None
    units : tuple of str
        Empty, or one entry per column.
    na_rep : str
    approx_zero : float, tuple, dict or None

    Examples
    --------
    >>> tab = Table(["Metric", "PSO", "APSO"], [["Rise time (s)", 1.2412, 0.7]],
    ...             caption="Roll angle")
    >>> print(tab.to_markdown())
    | Metric | PSO | APSO |
    | --- | --- | --- |
    | Rise time (s) | 1.24 | 0.700 |
    <BLANKLINE>
    Table: Roll angle
    >>> tab.cells
    (('Rise time (s)', '1.24', '0.700'),)
    """

    header: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    caption: str = ""
    title: str = ""
    notes: tuple[str, ...] = ()
    fmt: Any = field(default=None, compare=False)
    units: tuple[str, ...] = ()
    na_rep: str = "n/a"
    approx_zero: Any = field(default=None, compare=False)

    def __post_init__(self):
        if isinstance(self.header, str):
            raise TypeError(f"header must be a sequence of column headings, got {self.header!r}")
        header = tuple(str(h) for h in self.header)
        rows = tuple(tuple(r) for r in self.rows)
        for k, r in enumerate(rows):
            if len(r) != len(header):
                raise ValueError(f"rows[{k}] has {len(r)} cells but the header has {len(header)} columns")
        fmt = self.fmt
        if fmt is not None and not isinstance(fmt, str) and not callable(fmt):
            fmt = _per_column(fmt, header, "fmt", "None, a format spec string, a callable "
                              "or a sequence of those")
            for j, f in enumerate(fmt):
                _check_fmt(f, f"fmt[{j}]")
        units = () if self.units is None else self.units
        if isinstance(units, str):
            raise TypeError(f"units must be a sequence of str (one per column), got {units!r}")
        units = tuple("" if u is None else str(u) for u in units)
        if units and len(units) != len(header):
            raise ValueError(f"units has {len(units)} entries but the header has {len(header)} columns")
        object.__setattr__(self, "header", header)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "fmt", fmt)
        object.__setattr__(self, "units", units)
        if isinstance(self.notes, str):
            object.__setattr__(self, "notes", (self.notes,))
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))
        object.__setattr__(self, "caption", str(self.caption or ""))
        object.__setattr__(self, "title", str(self.title or ""))
        if not isinstance(self.na_rep, str):
            raise TypeError(f"na_rep must be a str, got {self.na_rep!r}")
        object.__setattr__(self, "approx_zero", _check_approx_zero(self.approx_zero, header))

    # -- cells ---------------------------------------------------------------
    @property
    def columns(self) -> tuple[str, ...]:
        """The column headings (same as `header`)."""
        return self.header

    @property
    def headings(self) -> tuple[str, ...]:
        """The headings as displayed: ``"name [unit]"`` where a column has a unit.

        Examples
        --------
        >>> Table(["t", "z"], [], units=["s", ""]).headings
        ('t [s]', 'z')
        """
        if not self.units:
            return self.header
        return tuple(f"{h} [{u}]" if u else h for h, u in zip(self.header, self.units))

    @property
    def shape(self) -> tuple[int, int]:
        """(number of body rows, number of columns)."""
        return (len(self.rows), len(self.header))

    def format_cell(self, value, column: int | None = None) -> str:
        """The text shown for one cell value.

        Parameters
        ----------
        value : str, number, bool or None
        column : int, optional
            Column index, for a per-column `fmt` (default: the first
            column's format, or the table's single one).

        Returns
        -------
        str

        Examples
        --------
        >>> Table(["a"], []).format_cell(float("nan"))
        'n/a'
        """
        if value is None:
            return ""
        if isinstance(value, str):
            return value
        if isinstance(value, (bool, np.bool_)):
            return str(bool(value))
        if isinstance(value, (int, float, np.integer, np.floating)):
            x = float(value)
            if math.isnan(x):
                return self.na_rep
            if math.isinf(x):
                return "inf" if x > 0 else "-inf"
            if isinstance(value, (int, np.integer)):
                return str(int(value))
            tol = self.approx_zero
            if isinstance(tol, tuple):
                tol = tol[column or 0]
            if isinstance(tol, float) and x != 0 and abs(x) < tol:
                return APPROX_ZERO
            fmt = self.fmt
            if isinstance(fmt, tuple):
                fmt = fmt[column or 0] if fmt else None
            if fmt is None:
                return _fmt_sig(x)
            return fmt(x) if callable(fmt) else format(x, fmt)
        return str(value)

    @property
    def cells(self) -> tuple[tuple[str, ...], ...]:
        """The body as displayed: every cell formatted to a str.

        Examples
        --------
        >>> t = Table(["", "a"], [["Overshoot (%)", 6.7e-14], ["Settling time (s)", 2e-3]],
        ...           approx_zero={"Overshoot (%)": 1e-3})
        >>> t.cells
        (('Overshoot (%)', '≈ 0'), ('Settling time (s)', '0.00200'))
        """
        if isinstance(self.approx_zero, dict):
            out = []
            for r in self.rows:
                tol = self.approx_zero.get(str(r[0]) if r else "")
                out.append(tuple(self._approx(v, tol) or self.format_cell(v, j)
                                 for j, v in enumerate(r)))
            return tuple(out)
        return tuple(tuple(self.format_cell(v, j) for j, v in enumerate(r)) for r in self.rows)

    @staticmethod
    def _approx(value, tol):
        """``"≈ 0"`` for a nonzero number below ``tol``, else None."""
        if tol is None or isinstance(value, (bool, np.bool_, str)) or value is None:
            return None
        if isinstance(value, (int, float, np.integer, np.floating)):
            x = float(value)
            if x != 0 and abs(x) < tol:
                return APPROX_ZERO
        return None

    def without_empty_columns(self) -> "Table":
        """The table without the columns whose every body cell shows nothing
        (``""``, ``"—"`` or ``"-"``); the first column always stays.

        Returns
        -------
        Table

        Examples
        --------
        >>> t = Table(["gain", "thesis", "tuned"], [["kp", 1.0, "—"], ["kd", 2.0, None]])
        >>> t.without_empty_columns().header
        ('gain', 'thesis')
        """
        cells = self.cells
        keep = [j for j in range(len(self.header))
                if j == 0 or not cells or any(r[j] not in _EMPTY for r in cells)]
        if len(keep) == len(self.header):
            return self

        def pick(seq):
            return [seq[j] for j in keep]

        az = self.approx_zero
        return Table(pick(self.header), [pick(r) for r in self.rows], caption=self.caption,
                     title=self.title, notes=self.notes,
                     fmt=pick(self.fmt) if isinstance(self.fmt, tuple) else self.fmt,
                     units=pick(self.units) if self.units else (), na_rep=self.na_rep,
                     approx_zero=pick(az) if isinstance(az, tuple) else az)

    # -- renderers -----------------------------------------------------------
    def to_markdown(self) -> str:
        """GitHub/pandoc pipe table, with title, caption and notes.

        Returns
        -------
        str

        Examples
        --------
        >>> print(Table(["x", "y"], [[1, 2.5]], notes=["y is measured"]).to_markdown())
        | x | y |
        | --- | --- |
        | 1 | 2.50 |
        <BLANKLINE>
        - y is measured
        """
        def esc(s):
            return s.replace("|", r"\|").replace("\n", " ")

        lines = []
        if self.title:
            lines += [f"**{esc(self.title)}**", ""]
        lines.append("| " + " | ".join(esc(h) for h in self.headings) + " |")
        lines.append("| " + " | ".join("---" for _ in self.header) + " |")
        lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in self.cells]
        if self.caption:
            lines += ["", f"Table: {self.caption}"]
        if self.notes:
            lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_markdown()

    def to_csv(self, path=None, *, raw: bool = False) -> str:
        """Comma-separated values: the headings, then the displayed cells.

        Parameters
        ----------
        path : str or path-like, optional
            If given, the CSV is also written there (UTF-8).
        raw : bool
            Write the numbers themselves (``repr`` of each float: every
            digit, ``nan`` for a missing entry, ``inf``) instead of the
            displayed cells (3 significant figures, ``≈ 0``, ``n/a``...),
            for reading back into numpy or pandas.  Default ``False``: the
            table as it reads.

        Returns
        -------
        str
            The CSV text.  Title, caption and notes are not included.

        Examples
        --------
        >>> Table(["x", "y"], [["a, b", 2.0]]).to_csv().splitlines()
        ['x,y', '"a, b",2.00']
        >>> Table(["x", "y"], [["a", 2 / 3], ["b", float("nan")]]).to_csv(raw=True).splitlines()
        ['x,y', 'a,0.6666666666666666', 'b,nan']
        """
        if not isinstance(raw, (bool, np.bool_)):
            raise TypeError(f"Table.to_csv: raw must be a bool, got {raw!r}")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.headings)
        w.writerows(self.cells if not raw else
                    [[_raw_cell(v) for v in r] for r in self.rows])
        text = buf.getvalue()
        if path is not None:
            with open(path, "w", encoding="utf-8", newline="") as fh:
                fh.write(text)
        return text

    def to_latex(self, label: str | None = None) -> str:
        """A LaTeX ``table`` with a booktabs ``tabular``.

        Parameters
        ----------
        label : str, optional
            ``\\label`` for cross-references.

        Returns
        -------
        str
            Needs ``\\usepackage{booktabs}``.

        Examples
        --------
        >>> print(Table(["x", "y (%)"], [["a_b", 1.0]]).to_latex())
        \\begin{table}[htbp]
        \\centering
        \\begin{tabular}{lr}
        \\toprule
        x & y (\\%) \\\\
        \\midrule
        a\\_b & 1.00 \\\\
        \\bottomrule
        \\end{tabular}
        \\end{table}
        """
        cells = self.cells
        align = "".join(
            "l" if j == 0 or any(_looks_textual(r[j]) for r in cells) else "r"
            for j in range(len(self.header))
        )
        lines = [r"\begin{table}[htbp]", r"\centering"]
        if self.caption or self.title:
            cap = self.caption or self.title
            lines.append(r"\caption{" + _latex_escape(cap) + "}")
        if label:
            lines.append(r"\label{" + label + "}")
        lines.append(r"\begin{tabular}{" + align + "}")
        lines.append(r"\toprule")
        lines.append(" & ".join(_latex_escape(h) for h in self.headings) + r" \\")
        lines.append(r"\midrule")
        lines += [" & ".join(_latex_escape(c) for c in r) + r" \\" for r in cells]
        lines.append(r"\bottomrule")
        lines.append(r"\end{tabular}")
        if self.notes:
            lines.append(r"\par\footnotesize " + r" \\ ".join(_latex_escape(n) for n in self.notes))
        lines.append(r"\end{table}")
        return "\n".join(lines)

    def to_html(self) -> str:
        """An HTML ``<table>`` (title or caption as ``<caption>``), then the notes.

        Returns
        -------
        str

        Examples
        --------
        >>> Table(["x"], [["a<b"]], title="T").to_html()
        '<table><caption>T</caption><thead><tr><th>x</th></tr></thead><tbody><tr><td>a&lt;b</td></tr></tbody></table>'
        """
        e = html.escape
        parts = ["<table>"]
        if self.caption or self.title:
            parts.append(f"<caption>{e(self.title or self.caption)}</caption>")
        parts.append("<thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in self.headings)
                     + "</tr></thead>")
        parts.append("<tbody>")
        for r in self.cells:
            parts.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>")
        parts.append("</tbody></table>")
        if self.title and self.caption:
            parts.append(f"<p>{e(self.caption)}</p>")
        if self.notes:
            parts.append("<ul>" + "".join(f"<li>{e(n)}</li>" for n in self.notes) + "</ul>")
        return "".join(parts)

    def _repr_html_(self) -> str:
        return self.to_html()

    def to_pandas(self):
        """A ``pandas.DataFrame`` of the raw cells (numbers stay numbers).

        Returns
        -------
        pandas.DataFrame
            Columns = `headings`; ``df.attrs`` holds title, caption, notes
            and units.

        Raises
        ------
        ImportError
            If pandas is not installed.

        Examples
        --------
        >>> df = Table(["x", "y"], [["a", 1.0]]).to_pandas()  # doctest: +SKIP
        >>> df.shape                                          # doctest: +SKIP
        (1, 2)
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError(
                "Table.to_pandas() needs pandas, which is not installed; "
                "install it (pip install pandas) or use to_csv()/to_markdown()"
            ) from exc
        df = pd.DataFrame([list(r) for r in self.rows], columns=list(self.headings))
        df.attrs.update(title=self.title, caption=self.caption, notes=list(self.notes),
                        units=list(self.units))
        return df


def _looks_textual(s: str) -> bool:
    if s in ("", "n/a"):
        return False
    try:
        float(s)
        return False
    except ValueError:
        return True


# ---------------------------------------------------------------------------
# compare
# ---------------------------------------------------------------------------

def _channel_titles(state: str) -> tuple[str, str]:
    """(heading, caption name) of a channel's table: ``("Roll angle (φ)", "roll angle")``,
    from the channel table's title ``"Roll angle φ"``; a signal that is not a
    channel is named by itself."""
    try:
        c = _channels.channel(state)
    except ValueError:
        return state, state
    words, symbol = c.title.rsplit(" ", 1) if " " in c.title else (c.title, "")
    if symbol and symbol != words:
        return f"{words} ({symbol})", f"{words[:1].lower()}{words[1:]} {symbol}"
    return c.title, c.title.lower()


#: metric -> (row label, kind); kind: "time", "percent" or "value" (channel units)
_METRIC_LABELS = {
    "SettlingTime": ("Settling time", "time"),
    "RiseTime": ("Rise time", "time"),
    "Overshoot": ("Overshoot", "percent"),
    "SteadyStateError": ("Steady-state error", "value"),
    "TransientTime": ("Transient time", "time"),
    "Undershoot": ("Undershoot", "percent"),
    "Peak": ("Peak deviation", "value"),
    "PeakTime": ("Peak time", "time"),
    "SettlingMin": ("Settling min", "value"),
    "SettlingMax": ("Settling max", "value"),
    "MaxError": ("Max error", "value"),
    "MaxErrorTime": ("Max error time", "time"),
    "MaxExcursion": ("Max excursion", "value"),
    "MaxExcursionTime": ("Max excursion time", "time"),
    # control activity (quadctl.activity), of the channel's wrench input
    "Saturated": ("Saturated samples", "percent"),
    "SignChanges": ("Sign changes of the input", "rate"),
    "TotalVariation": ("Total variation of the input", "input"),
    "PeakRotorSpeed": ("Peak rotor speed", "rotor"),
}

_ACTIVITY = ("Saturated", "SignChanges", "TotalVariation", "PeakRotorSpeed")
"""The metrics measured from a run's activity, not from its step response."""


def _channel_unit(ch: str) -> tuple[str, float]:
    """(display unit, factor from SI) for a channel's values."""
    try:
        c = _channels.channel(ch)
    except ValueError:
        return "", 1.0
    return c.display_unit, c.scale


def _metric_unit(metric: str, ch: str) -> tuple[str, float]:
    kind = _METRIC_LABELS[metric][1]
    if kind == "time":
        return "s", 1.0
    if kind == "percent":
        return "%", 1.0
    if kind == "rate":
        return "1/s", 1.0
    if kind == "rotor":
        return "rad/s", 1.0
    if kind == "input":
        return ("N" if _input_of(ch) == "U1" else "N m"), 1.0
    return _channel_unit(ch)


def _input_of(ch: str) -> str | None:
    try:
        return _channels.channel(ch).input
    except ValueError:
        return None


def _activity_value(act, metric: str, ch: str) -> float:
    """A control-activity metric of one run for one channel (its wrench input)."""
    if metric == "Saturated":
        return 100.0 * act.saturated_fraction
    if metric == "PeakRotorSpeed":
        return act.peak_rotor_speed
    u = _input_of(ch)
    if u is None:
        return _NAN
    return act.sign_changes_per_second[u] if metric == "SignChanges" else act.total_variation[u]


def _activities(results) -> dict:
    """label -> ControlActivity of every run that did not diverge."""
    from .activity import control_activity

    need = ("wrench", "omega", "saturated", "params")
    return {str(lb): control_activity(r) for lb, r in results.items()
            if _is_simresult(r) and all(hasattr(r, f) for f in need)
            and not getattr(r, "diverged", False)}


def _flags(acts: dict, ch: str | None) -> list:
    """The notes of runs that saturated, or chattered on ``ch``'s input (any input if None)."""
    from .activity import activity_flags

    u = None if ch is None else _input_of(ch)
    out = []
    for label, a in acts.items():
        out += [n for n in activity_flags(label, a)
                if "changed sign" not in n or u is None or f": {u} changed" in n]
    return out


def _metric_label(metric: str, ch: str) -> str:
    unit, _ = _metric_unit(metric, ch)
    label = _METRIC_LABELS[metric][0]
    return f"{label} ({unit})" if unit else label


def _collect(results, channels, st, rt) -> tuple[list[str], dict[str, dict[str, StepInfo]]]:
    if not isinstance(results, Mapping):
        raise TypeError(f"results must be a mapping label -> result, got {type(results).__name__}")
    if len(results) == 0:
        raise ValueError("results is empty")
    want = None if channels is None else (
        [_canonical(channels)] if isinstance(channels, str) else [_canonical(c) for c in channels]
    )
    table: dict[str, dict[str, StepInfo]] = {}
    order: list[str] = []
    for label, res in results.items():
        label = str(label)
        if isinstance(res, StepInfo):
            ch = res.channel if res.channel is not None else (want[0] if want and len(want) == 1 else None)
            if ch is None:
                raise ValueError(
                    f"results[{label!r}] is a StepInfo without a channel name; "
                    "pass channels='<name>' or a dict channel -> StepInfo"
                )
            infos = {_canonical(ch): res}
        elif isinstance(res, Mapping):
            infos = {}
            for ch, info in res.items():
                if not isinstance(info, StepInfo):
                    raise TypeError(f"results[{label!r}][{ch!r}] is {type(info).__name__}, not a StepInfo")
                infos[_canonical(str(ch))] = info
        elif _is_simresult(res):
            infos = stepinfo(res, channel=want, settling_threshold=st, rise_limits=rt)
        else:
            raise TypeError(
                f"results[{label!r}] is {type(res).__name__}; expected a SimulationResult, "
                "a StepInfo or a dict channel -> StepInfo"
            )
        for ch, info in infos.items():
            if not info.unstable and (
                not math.isclose(info.settling_threshold, st)
                or not all(math.isclose(a, b) for a, b in zip(info.rise_limits, rt))
            ):
                raise ValueError(
                    f"results[{label!r}][{ch!r}] was computed with a {_pct(info.settling_threshold)} % "
                    f"settling band and {_pct(info.rise_limits[0])}-{_pct(info.rise_limits[1])} % rise, "
                    f"but the table uses {_pct(st)} % and {_pct(rt[0])}-{_pct(rt[1])} %; "
                    "pass matching settling_threshold/rise_limits"
                )
            if ch not in order:
                order.append(ch)
        table[label] = infos
    if want is not None:
        order = want
    return order, table


def _cell(info: StepInfo | None, metric: str, ch: str, label: str, notes: list[str],
          act=None):
    if metric in _ACTIVITY:
        if info is not None and info.unstable:
            return info.reason or "unstable"
        value = _NAN if act is None else _activity_value(act, metric, ch)
        if not math.isfinite(value):
            why = ("no run to measure it from (a StepInfo)" if act is None
                   else "the channel has no wrench input of its own")
            _na(notes, label, ch, metric, why)
            return _NAN
        return value
    if info is None:
        note = f"n/a: {label}, {ch}: no data for this channel"
        if note not in notes:
            notes.append(note)
        return _NAN
    if info.unstable:
        return info.reason or "unstable"
    value = float(getattr(info, metric))
    if not math.isfinite(value):  # never a NaN or an inf as a number in a table
        why = info.reason or ("undefined" if math.isnan(value) else f"not finite ({value})")
        _na(notes, label, ch, metric, why)
        return _NAN
    _, factor = _metric_unit(metric, ch)
    return value * factor


def _na(notes: list, label: str, ch: str, metric: str, why: str) -> None:
    """Record an n/a cell as ``(ch, why, labels, metrics)``: one note per channel and reason
    (:func:`_notes` writes them), not one per cell."""
    for n in notes:
        if isinstance(n, list) and n[0] == ch and n[1] == why:
            if label not in n[2]:
                n[2].append(label)
            if metric not in n[3]:
                n[3].append(metric)
            return
    notes.append([ch, why, [label], [metric]])


def _notes(notes: list) -> list:
    """The table's notes, the n/a ones grouped: ``"n/a: psi (SettlingTime, RiseTime) of
    PID, SMC: <why>"``."""
    out = []
    for n in notes:
        if isinstance(n, list):
            ch, why, labels, metrics = n
            out.append(f"n/a: {ch} ({', '.join(metrics)}) of {', '.join(labels)}: {why}")
        else:
            out.append(n)
    return out


class Tables(dict):
    """A dict of name -> :class:`Table` that prints as its tables, one after the other.

    What :func:`compare` returns for several channels: ``print`` (or a notebook)
    shows every table in Markdown (HTML), ``to_markdown``, ``to_html`` and
    ``to_latex`` join the tables' own.

    Examples
    --------
    >>> t = Tables(a=Table(["x"], [[1.0]], title="A"), b=Table(["x"], [[2.0]], title="B"))
    >>> print(t)
    **A**
    <BLANKLINE>
    | x |
    | --- |
    | 1.00 |
    <BLANKLINE>
    **B**
    <BLANKLINE>
    | x |
    | --- |
    | 2.00 |
    """

    def to_markdown(self) -> str:
        """The tables' Markdown, separated by blank lines."""
        return "\n\n".join(t.to_markdown() for t in self.values())

    def to_html(self) -> str:
        """The tables' HTML, one after the other."""
        return "\n".join(t.to_html() for t in self.values())

    def to_latex(self) -> str:
        """The tables' LaTeX, one after the other."""
        return "\n\n".join(t.to_latex() for t in self.values())

    def __str__(self) -> str:
        return self.to_markdown()

    def _repr_html_(self) -> str:
        return self.to_html()


def compare(
    results,
    channels=None,
    metrics=("SettlingTime", "RiseTime", "Overshoot", "SteadyStateError"),
    *,
    layout: str = "wide",
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    fmt=None,
):
    """Side-by-side step-response metrics of several runs, laid out like the
    thesis's Tables 5.1-5.14.

    Parameters
    ----------
    results : mapping
        ``label -> run``, where a run is a quadctl ``SimulationResult``
        (analysed with :func:`stepinfo`), a :class:`StepInfo` (one channel;
        its ``channel`` names it) or a dict ``channel -> StepInfo``.  Labels
        become the columns (e.g. "Trial and error", "Standard PSO",
        "Adaptive PSO").  StepInfo values are taken to be in SI units, as
        :func:`stepinfo` returns them for a simulation (rad, m).
    channels : str or sequence of str, optional
        Channels to tabulate, by any name :func:`quadctl.channels.channel`
        knows (``phi`` or ``roll``, ``z`` or ``altitude``, ...).  Default: every
        channel found in `results`, in order of appearance.
    metrics : sequence of str, optional
        :class:`StepInfo` field names, one table row each.  Default: the
        thesis's four rows.  Units are shown in the row labels: times in s,
        overshoot/undershoot in %, values (SteadyStateError, Peak,
        SettlingMin, SettlingMax) in each channel's display unit (deg for
        the angles, converted from rad; m for the positions).  The control
        activity of SimulationResults (:mod:`quadctl.activity`) is there too:
        ``"Saturated"`` (% of samples), ``"SignChanges"`` (of the channel's
        wrench input, per second), ``"TotalVariation"`` (of that input) and
        ``"PeakRotorSpeed"`` (rad/s).  Whatever the metrics, a run that
        saturated a rotor or chattered on the channel's input is named in
        the table's notes.
    layout : {"wide", "long"}, optional
        "wide": one table per channel, rows = metrics, columns = labels (the
        thesis's layout).  "long": one table, one row per
        label x channel x metric, columns ``Label, Channel, Metric, Unit,
        Value``.
    settling_threshold, rise_limits : optional
        Passed to :func:`stepinfo` for SimulationResults; StepInfo inputs
        must have been computed with the same values (else ValueError).
        Both appear in the caption ("2 % settling band, 10-90 % rise").
    fmt : str or callable, optional
        Number format of the returned table(s), see :class:`Table`.

    Returns
    -------
    Table or Tables
        ``layout="wide"`` and `channels` a single name: one :class:`Table`.
        ``layout="wide"`` otherwise: a :class:`Tables`, a dict ``channel ->
        Table`` (even for a one-element list) that prints as its tables.  ``layout="long"``: one :class:`Table`.

        A run that diverged shows ``"unstable (t = 3.21 s)"`` in every one of
        its cells, never a number; a characteristic that does not exist
        shows "n/a" and the reason is listed in ``Table.notes``.

    Raises
    ------
    ValueError
        Unknown metric or layout, empty `results`, StepInfo computed with
        other thresholds.
    TypeError
        `results` not a mapping, or a run of an unsupported type.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 2001)
    >>> runs = {"slow": {"z": stepinfo(3 + (1 - np.exp(-t)), t, yfinal=4.0, channel="z")},
    ...         "fast": {"z": stepinfo(3 + (1 - np.exp(-4 * t)), t, yfinal=4.0, channel="z")}}
    >>> print(compare(runs, channels="z"))
    **Altitude (z)**
    <BLANKLINE>
    | Altitude (z) | slow | fast |
    | --- | --- | --- |
    | Settling time (s) | 3.91 | 0.978 |
    | Rise time (s) | 2.20 | 0.549 |
    | Overshoot (%) | 0 | 0 |
    | Steady-state error (m) | 4.54e-05 | 0 |
    <BLANKLINE>
    Table: Time-response specifications for the altitude z (2 % settling band, 10-90 % rise)
    """
    st, rt = _check_options(settling_threshold, rise_limits)
    _v.choice(layout, "layout", ("wide", "long"))
    if isinstance(metrics, str):
        metrics = (metrics,)
    metrics = tuple(metrics)
    for m in metrics:
        if not isinstance(m, str) or m not in _METRIC_LABELS:
            raise ValueError(f"unknown metric {m!r}; choose from {list(_METRIC_LABELS)}")
    if not metrics:
        raise ValueError("metrics is empty")
    order, table = _collect(results, channels, st, rt)
    acts = _activities(results)
    labels = list(table)
    bands = f"{_pct(st)} % settling band, {_pct(rt[0])}-{_pct(rt[1])} % rise"

    if layout == "long":
        rows, notes = [], []
        for label in labels:
            for ch in order:
                info = table[label].get(ch)
                for m in metrics:
                    unit, _ = _metric_unit(m, ch)
                    rows.append([label, ch, _METRIC_LABELS[m][0], unit,
                                 _cell(info, m, ch, label, notes, acts.get(label))])
        notes = _notes(notes) + _flags(acts, None)
        return Table(
            ["Label", "Channel", "Metric", "Unit", "Value"],
            rows,
            caption=f"Time-response specifications ({bands})",
            title="Step-response metrics",
            notes=notes,
            fmt=fmt,
        )

    out = Tables()
    for ch in order:
        head, name = _channel_titles(ch)
        rows, notes = [], []
        for m in metrics:
            rows.append([_metric_label(m, ch)] + [_cell(table[lb].get(ch), m, ch, lb, notes,
                                                        acts.get(lb)) for lb in labels])
        notes = _notes(notes) + _flags(acts, ch)
        out[ch] = Table(
            [head, *labels],
            rows,
            caption=f"Time-response specifications for the {name} ({bands})",
            title=head,
            notes=notes,
            fmt=fmt,
        )
    if isinstance(channels, str):
        return out[order[0]]
    return out

"""The reproduction report: the study's sections rendered to a folder.

:func:`reproduce` runs every section of :mod:`quadctl.thesis.study` and
writes, as each section returns, its tables (``tables/<name>.csv``) and
figures (``figures/<name>.png``); at the end ``report.md`` and a
self-contained ``report.html`` (figures inlined; Markdown rendered by
``markdown-it-py``).  Rendering touches nothing but the output folder: no
working-directory change, no matplotlib backend switch (figures are saved
with ``Figure.savefig`` and closed).

The output folder is checked before any work (:func:`prepare_out`): it is
created if needed and must be writable, and a folder that holds an earlier
report is refused unless ``overwrite=True``, which first removes that
report's files, so two runs never mix.  A run stopped by Ctrl-C writes the
report of the sections done so far, marked INTERRUPTED at its top
(:attr:`Study.interrupted`); a failed section is listed at the top
(:attr:`Study.errors`).

Examples
--------
>>> from quadctl.thesis.report import render_markdown
>>> from quadctl.thesis.study import Block, Section
>>> s = Section(key="demo", title="Demo", content=(Block("text", "Hello **world**."),))
>>> print(render_markdown([s], title="Report"))
# Report
<BLANKLINE>
## Demo
<BLANKLINE>
Hello **world**.
<BLANKLINE>
"""

from __future__ import annotations

import base64
import html
import os
import re
import signal
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .._files import MANIFEST, Manifest, writable_folder
from .._progress import Progress
from .findings import summary_table, thesis_claims
from .published import TABLES
from .study import (OVERSHOOT_FREE, PIDSection, Section, StudyConfig, section_backstepping,
                    section_comparison, section_distance, section_embedded, section_findings,
                    section_pid, section_smc, slug, tune_scenario)
from .scenarios import study_scenario
from .beyond import section_beyond  # beyond the thesis: which law works where
from .digital import section_digital  # the digital loop: which law survives

__all__ = ["Study", "reproduce", "prepare_out", "write_section", "render_markdown",
           "render_html", "render_summary", "write_report", "REPORT_TITLE", "REPORT_FILES",
           "SUMMARY_TITLE"]

REPORT_TITLE = "quadctl reproduction of chapter 5 (Sayed 2019)"
"""Heading of ``report.md``."""

SUMMARY_TITLE = "Findings: the thesis's claims on quadctl's model"
"""Heading of the report's first section, the one-screen summary."""

REPORT_FILES = ("report.md", "report.html", "tables", "figures")
"""What :func:`reproduce` writes into its folder (two files, two folders)."""

_STYLE = ("body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
          "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
          "td,th{border:1px solid #bbb;padding:3px 6px}th{background:#eee}"
          "img{max-width:100%}")


@dataclass(frozen=True)
class Study:
    """What one reproduction run found, section by section.

    Attributes
    ----------
    config : StudyConfig
        Budgets and seed of the run.
    out : pathlib.Path
        The report folder.
    sections : tuple of Section
        Every section that returned, in report order.
    errors : tuple of (str, str)
        ``(section, message)`` of each section that failed.
    timings : Mapping
        Section name -> wall time [s].
    figure_paths : Mapping
        Figure name -> PNG path.
    interrupted : str
        Empty for a run that was not interrupted; else what Ctrl-C cut short
        (``"5.1 PID, during the PID pso tuning"``).  Then :attr:`sections`
        holds only the sections completed before, and the report says so at
        its top.
    interrupted_tuning : Mapping
        The tuning Ctrl-C stopped, if it was one: its key (as in
        :attr:`tunings`: ``"pid_pso"``, ``"smc"``...) -> TuningResult with
        the best gains so far (no section uses them).
    not_run : tuple of str
        Sections that did not run because of the interruption.
    """

    config: StudyConfig
    out: Path
    sections: tuple = ()
    errors: tuple = ()
    timings: Mapping = field(default_factory=dict)
    figure_paths: Mapping = field(default_factory=dict)
    interrupted: str = ""
    interrupted_tuning: Mapping = field(default_factory=dict)
    not_run: tuple = ()

    @property
    def complete(self) -> bool:
        """Whether every section ran and none failed."""
        return not self.interrupted and not self.errors

    def section(self, key: str) -> Section:
        """The section of a key (``"pid"``, ``"smc"``...).

        Parameters
        ----------
        key : str

        Returns
        -------
        Section

        Raises
        ------
        KeyError
            If no section of that key returned; the message lists those that did.
        """
        for s in self.sections:
            if s.key == key:
                return s
        raise KeyError(f"no section {key!r} in this study; it has "
                       f"{[s.key for s in self.sections]}")

    def _merged(self, attr):
        out = {}
        for s in self.sections:
            out.update(getattr(s, attr))
        return out

    @property
    def tables(self) -> dict:
        """Table name -> :class:`~quadctl.Table`, over every section."""
        return self._merged("tables")

    @property
    def figures(self) -> dict:
        """Figure name -> PNG path of the written figure."""
        return dict(self.figure_paths)

    @property
    def findings(self) -> dict:
        """Every section's findings, merged (``"claims"``: the findings table as a dict)."""
        return self._merged("findings")

    @property
    def claims(self) -> tuple:
        """The thesis's claims with their cases and verdicts
        (:func:`quadctl.thesis.findings.thesis_claims` of the sections)."""
        return thesis_claims(self.sections, overshoot_free=OVERSHOOT_FREE)

    @property
    def tunings(self) -> dict:
        """``"pid_pso"``, ``"pid_apso"``, ``"backstepping"``, ``"smc"`` -> TuningResult."""
        out = {}
        for s in self.sections:
            if hasattr(s, "tunings"):
                out.update({f"{s.key}_{k}": v for k, v in s.tunings.items()})
            elif getattr(s, "tuning", None) is not None:
                out[s.key] = s.tuning
        return out

    @property
    def stepinfo(self) -> dict:
        """``(section, label)`` -> channel -> StepInfo."""
        return {(s.key, lab): v for s in self.sections
                for lab, v in getattr(s, "stepinfo", {}).items()}


# ----------------------------------------------------------------------------
# rendering
# ----------------------------------------------------------------------------
def write_section(section: Section, out) -> dict:
    """Write a section's tables (CSV) and figures (PNG) under ``out``; close the figures.

    Parameters
    ----------
    section : Section
    out : str or pathlib.Path
        The report folder (``tables/`` and ``figures/`` are created in it).

    Returns
    -------
    dict
        Figure name -> path of its PNG.
    """
    out = Path(out)
    manifest = Manifest(out)
    if section.tables:
        (out / "tables").mkdir(parents=True, exist_ok=True)
    for name, table in section.tables.items():
        table.to_csv(out / "tables" / f"{slug(name)}.csv")
        manifest.record(out / "tables" / f"{slug(name)}.csv")
    paths = {}
    if section.figures:
        import matplotlib.pyplot as plt  # only to release pyplot-managed figures

        (out / "figures").mkdir(parents=True, exist_ok=True)
        for name, fig in section.figures.items():
            path = out / "figures" / f"{slug(name)}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            manifest.record(path)
            paths[name] = path
    return paths


def _figure_link(name):
    return f"![{name}](figures/{slug(name)}.png)"


def render_markdown(sections, *, title: str = REPORT_TITLE, preamble=()) -> str:
    """The report's Markdown: a heading, preamble paragraphs, one part per section.

    Tables are rendered by :meth:`Table.to_markdown`, without the columns that
    show nothing in any row (:meth:`Table.without_empty_columns`; their CSV
    keeps them); figures are linked as ``figures/<slug(name)>.png``.

    Parameters
    ----------
    sections : sequence of Section
    title : str
    preamble : sequence of str
        Markdown paragraphs after the heading.

    Returns
    -------
    str
    """
    parts = [f"# {title}", *preamble]
    for s in sections:
        parts.append(f"## {s.title}")
        for b in s.content:
            if b.kind == "text":
                parts.append(b.value)
            elif b.kind == "table":
                parts.append(s.tables[b.value].without_empty_columns().to_markdown())
            elif b.kind == "figure":
                parts.append(_figure_link(b.value))
            else:
                raise ValueError(f"section {s.key!r}: unknown block kind {b.kind!r}")
    return "\n\n".join(p.rstrip("\n") for p in parts) + "\n"


def render_html(markdown_text: str, base=None, *, title: str = REPORT_TITLE) -> str:
    """A self-contained HTML page of the report's Markdown (``markdown-it-py``).

    Parameters
    ----------
    markdown_text : str
    base : str or pathlib.Path, optional
        Folder the figure links are relative to; each linked PNG found there
        is inlined as a ``data:`` URI.
    title : str

    Returns
    -------
    str

    Examples
    --------
    >>> page = render_html("| a | b |\\n| --- | --- |\\n| 1 | 2 |\\n")
    >>> "<table>" in page and "<td>1</td>" in page
    True
    """
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(markdown_text)
    if base is not None:
        # the figures go in after rendering: Markdown never parses the images' bytes
        base = Path(base)

        def inline(m):
            path = base / html.unescape(m.group(1))
            if not path.is_file():
                return m.group(0)
            data = base64.b64encode(path.read_bytes()).decode()
            return f'<img src="data:image/png;base64,{data}"'

        body = re.sub(r'<img src="(figures/[^"\s]+\.png)"', inline, body)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{_STYLE}</style></head><body>{body}</body></html>")


def render_summary(claims, config=None) -> str:
    """The report's first section: each claim of the thesis, its verdict, the deciding number.

    Parameters
    ----------
    claims : sequence of quadctl.thesis.findings.Claim
    config : StudyConfig, optional
        The run's budget, stated under the table with the cost horizons.

    Returns
    -------
    str
        Markdown: a heading, one sentence, the table
        (:func:`~quadctl.thesis.findings.summary_table`) and one line of
        budget and horizons; about 20 lines, one screen.

    Examples
    --------
    >>> from quadctl.thesis.findings import Claim
    >>> c = Claim("SMC has no overshoot (5.3)", (({}, True),), "largest 0.002 %")
    >>> print(render_summary([c]))                        # doctest: +ELLIPSIS
    ## Findings: the thesis's claims on quadctl's model
    <BLANKLINE>
    Each claim of chapter 5 on this run: ...
    <BLANKLINE>
    | the thesis claims | verdict | deciding number |
    | --- | --- | --- |
    | SMC has no overshoot (5.3) | **confirmed** | largest 0.002 % |
    <BLANKLINE>
    Horizons: ...
    """
    lines = [f"## {SUMMARY_TITLE}",
             "Each claim of chapter 5 on this run: **confirmed** (in every case), **not "
             "confirmed** (in none, or not in all of a claim's own cases), or **depends on** "
             "what decides it; the deciding number names its run. Details below."]
    if claims:
        t = summary_table(claims)
        rows = [[r[0], f"**{r[1]}**", r[2]] for r in t.cells]
        lines.append("\n".join(["| " + " | ".join(t.header) + " |",
                                "| " + " | ".join("---" for _ in t.header) + " |",
                                *["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |"
                                  for r in rows]]))
    else:
        lines.append("No claim could be checked: the sections it needs did not run.")
    tune_h, eval_h = tune_scenario().t_final, study_scenario(15).t_final
    foot = (f"Horizons: the tunings minimize eq 5.1 over {tune_h:g} s; every cost in the "
            f"tables is eq 5.1 over the {eval_h:g} s evaluation run.")
    if config is not None:
        foot = (f"Budget: {'quick' if config.quick else 'full'}, seed {config.seed}"
                + (" (the tuning claims are indicative at this budget)" if config.quick else "")
                + ". " + foot)
    lines.append(foot)
    return "\n\n".join(lines)


def _budget(cfg, key):
    return cfg.pid_budget if key.startswith("pid") else cfg.law_budget


def _tuning_words(key):
    """A tuning's key in words: ``"pid_apso_limited"`` -> ``"PID APSO, limited rotors"``."""
    words = {"pid": "PID", "pso": "PSO", "apso": "APSO", "smc": "sliding mode",
             "limited": ", limited rotors"}
    out = " ".join(words.get(w, w) for w in key.split("_")).replace(" ,", ",")
    return out + (" APSO" if key in ("backstepping", "smc") else "")


def _tuning_used(name, res, cfg):
    pop, it = _budget(cfg, name)
    nit = getattr(res.optimizer_result, "nit", None)
    its = f"{nit} of {it} iterations" if nit is not None else f"{it} iterations budgeted"
    return (f"{_tuning_words(name)}: {its} (population {pop}), {res.n_simulations} simulations"
            + (" (INTERRUPTED)" if getattr(res, "interrupted", False) else ""))


def _preamble(study: Study):
    cfg = study.config
    head = []
    if study.interrupted:
        cut = "".join(f" The {k} tuning stopped after {t.n_simulations} simulations; its "
                      "best-so-far gains are not used anywhere in this report."
                      for k, t in study.interrupted_tuning.items())
        head.append(f"**INTERRUPTED** (Ctrl-C) in section {study.interrupted}.{cut} This "
                    "report holds only the sections completed before the interruption"
                    + (f"; not run: {', '.join(study.not_run)}" if study.not_run else "")
                    + ". It is not a complete reproduction: run `quadctl reproduce` again.")
    done = [n for n in TABLES if f"table {n}" in study.tables]
    missing = [n for n in TABLES if n not in done]
    used = [_tuning_used(k, v, cfg)
            for k, v in {**study.tunings, **study.interrupted_tuning}.items()]
    head.append(f"Budget: {'quick' if cfg.quick else 'full'} (PID tunings {cfg.pid_budget[0]} x "
                f"{cfg.pid_budget[1]}, SMC/backstepping tunings {cfg.law_budget[0]} x "
                f"{cfg.law_budget[1]}), seed {cfg.seed}. Budget used: "
                + ("; ".join(used) if used else "no tuning") + ".")
    head.append("Tables reproduced: " + (", ".join(done) if done else "none") + "."
                + (f" Not reproduced: {', '.join(missing)}." if missing else ""))
    if study.timings:
        head.append("Timings: " + ", ".join(f"{k} {v:.1f} s" for k, v in study.timings.items()))
    if study.errors:
        head.append("**Sections that failed** (the rest of the report is complete):")
        head.append("\n".join(f"- {name}: `{msg}`" for name, msg in study.errors))
    # the findings first (after an interruption notice), then the run's details
    head = head[:1] + [render_summary(study.claims, cfg), "## The run"] + head[1:] \
        if study.interrupted else [render_summary(study.claims, cfg), "## The run"] + head
    return head


def write_report(study: Study) -> Path:
    """Write ``report.md`` and ``report.html`` of a study into ``study.out``.

    The sections' tables and figures must have been written already
    (:func:`write_section`); the HTML inlines the figures.  The report of an
    interrupted study says INTERRUPTED in its heading and first paragraph
    (what was cut short, which sections did not run, the budget used).

    Parameters
    ----------
    study : Study

    Returns
    -------
    pathlib.Path
        The path of ``report.md``.
    """
    out = Path(study.out)
    out.mkdir(parents=True, exist_ok=True)
    title = REPORT_TITLE + (" — INTERRUPTED" if study.interrupted else "")
    text = render_markdown(study.sections, title=title, preamble=_preamble(study))
    (out / "report.md").write_text(text, encoding="utf-8")
    (out / "report.html").write_text(render_html(text, out, title=title), encoding="utf-8")
    Manifest(out).record(out / "report.md", out / "report.html")
    return out / "report.md"


def _earlier_report(out: Path) -> list:
    """The entries of :data:`REPORT_FILES` in ``out`` (folders only when not empty)."""
    found = []
    for n in REPORT_FILES:
        p = out / n
        if p.is_dir() and not p.is_symlink():
            if any(p.iterdir()):
                found.append(n)
        elif p.exists() or p.is_symlink():
            found.append(n)
    return found


def prepare_out(out, *, overwrite: bool = False, say=None) -> Path:
    """Check the report folder before any work; with ``overwrite``, clear an earlier report.

    The folder is created if needed and must be writable.  If it holds an
    earlier report (any of :data:`REPORT_FILES`; an empty ``tables`` or
    ``figures`` folder does not count), it is refused unless
    ``overwrite=True``; then the files of the earlier run (``report.md``,
    ``report.html``, ``tables/*.csv``, ``figures/*.png`` as the folder's
    manifest ``.quadctl-manifest.json`` lists them, unchanged since) are
    removed, so the new run's files never stand next to the old run's.  A
    file of those kinds that quadctl did not write there, or that was
    edited since, is never removed: the folder is refused, naming it.
    Other files are left alone.

    Parameters
    ----------
    out : str or pathlib.Path
    overwrite : bool
    say : callable, optional
        Told what was removed (one line).

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    FileExistsError
        An earlier report in ``out`` and ``overwrite=False``, or ``tables`` /
        ``figures`` in ``out`` are files.
    NotADirectoryError, PermissionError, OSError
        ``out`` is a file, cannot be created or is not writable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = (pathlib.Path(d) / "report.md").write_text("an earlier run")
    ...     prepare_out(d)                                      # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    FileExistsError: ... holds an earlier report (report.md); ...
    """
    if not isinstance(overwrite, bool):
        raise TypeError(f"overwrite must be a bool, got {overwrite!r}")
    out = writable_folder(out, "out")
    for sub in ("tables", "figures"):
        if (out / sub).exists() and not (out / sub).is_dir():
            raise FileExistsError(f"out: {out / sub} is a file; the report needs a folder "
                                  "of that name")
    found = _earlier_report(out)
    if found and not overwrite:
        raise FileExistsError(f"out: {out} holds an earlier report ({', '.join(found)}); "
                              "choose another folder or overwrite it (--overwrite), which "
                              "removes the earlier report first")
    if found:
        files = [out / n for n in ("report.md", "report.html")
                 if (out / n).is_file() or (out / n).is_symlink()]
        for sub, pattern in (("tables", "*.csv"), ("figures", "*.png")):
            if (out / sub).is_dir():
                files += sorted((out / sub).glob(pattern))
        manifest = Manifest(out)
        mine = set(manifest.ours(files))
        foreign = [f for f in files if f not in mine]
        if foreign:
            shown = ", ".join(str(f.relative_to(out)) for f in foreign[:8])
            more = f" and {len(foreign) - 8} more" if len(foreign) > 8 else ""
            raise FileExistsError(
                f"out: {out} holds files that an earlier quadctl run did not write there, or "
                f"that were edited since ({shown}{more}; its manifest {MANIFEST} lists what "
                f"quadctl wrote): --overwrite replaces only quadctl's own files, so move "
                f"those or choose another folder")
        for f in files:
            f.unlink()
        manifest.forget(*files)
        for sub in ("tables", "figures"):
            if (out / sub).is_dir() and not any((out / sub).iterdir()):
                (out / sub).rmdir()
        if say is not None and files:
            say(f"--overwrite: removed the {len(files)} files of the earlier report in {out}")
    return out


# ----------------------------------------------------------------------------
# the whole run
# ----------------------------------------------------------------------------
def reproduce(out="reproduction", quick: bool = False, jobs: int | None = None,
              progress: bool = True, seed: int = 2019, *, overwrite: bool = False) -> Study:
    """Re-run the thesis's chapter 5 and write a report folder.

    Parameters
    ----------
    out : str or pathlib.Path
        Report folder: ``report.md``, ``report.html`` (self-contained),
        ``tables/*.csv``, ``figures/*.png``.  Checked before any work
        (:func:`prepare_out`).
    quick : bool
        Small tuning budgets (for CI; under a minute).
    jobs : int, optional
        Threads for batch simulations, and processes the reading studies of
        sections 5.1-5.3 score their readings in (each reading is a closed
        loop of its own to build; default: all cores; 1: everything in this
        process).
    progress : bool
        Print progress to stderr.
    seed : int
        Seed of the PSO/APSO tunings.
    overwrite : bool
        Replace an earlier report in ``out`` (removed before the run starts);
        ``False``: such a folder is refused.

    Returns
    -------
    Study
        Every section's tables, figures, runs, tunings and findings;
        :attr:`Study.interrupted` and :attr:`Study.errors` say whether it
        is complete.

    Raises
    ------
    FileExistsError, NotADirectoryError, PermissionError, OSError
        From :func:`prepare_out`, before any work.
    ValueError
        A bad budget, seed or ``jobs`` (from :class:`StudyConfig`), before
        any work.

    Notes
    -----
    A section that fails is listed at the top of the report and the others
    still run.  Ctrl-C (``KeyboardInterrupt``, also when a tuning returns
    interrupted) stops the study: the report of the sections completed so
    far is written, marked INTERRUPTED at its top with what was cut short
    and the budget used, and the study is returned with
    :attr:`Study.interrupted` set (the command line then exits with status
    130).  Each section's files are written as soon as it returns.

    Examples
    --------
    >>> from quadctl.thesis import reproduce
    >>> study = reproduce("reproduction", quick=True, progress=False)  # doctest: +SKIP
    >>> study.complete, study.tables["table 5.1"].to_latex()           # doctest: +SKIP
    """
    cfg = StudyConfig.make(quick=quick, seed=seed, jobs=jobs)
    out = prepare_out(out, overwrite=overwrite)
    log = Progress("quadctl reproduce", enabled=progress)
    sections, errors, timings, paths = [], [], {}, {}
    interrupted, cut_tuning, not_run = "", {}, []

    def readings():
        """The readings the law sections chose (the defaults for those that failed):
        the backstepping's and the sliding mode's whole readings, so the later
        sections fly their plant options (supply) and A5 too."""
        out = {}
        for s in sections:
            if isinstance(s, PIDSection) and s.reading:
                out["pid"] = dict(s.reading)
            elif s.key in ("backstepping", "smc") and getattr(s, "reading", None) is not None:
                out[s.key] = s.reading
        return out

    pool = _ReadingPool(cfg)
    steps = (("5.1 PID", lambda: section_pid(cfg, progress=log, workers=pool.get())),
             ("5.2 backstepping",
              lambda: section_backstepping(cfg, progress=log, workers=pool.get())),
             ("5.3 sliding mode", lambda: section_smc(cfg, progress=log, workers=pool.get())),
             ("5.4 comparison",
              lambda: section_comparison(cfg, readings=readings(), progress=log)),
             ("beyond the thesis", lambda: section_beyond(cfg, readings=readings(), progress=log)),
             ("digital loop", lambda: section_digital(cfg, readings=readings(), progress=log)),
             ("embedded cost", lambda: section_embedded(cfg, readings=readings(), progress=log)))
    try:
        for i, (name, run) in enumerate(steps):
            if i == _LAST_READING_STEP + 1:
                pool.close()  # the reading studies are done: release the worker processes
            t0 = time.perf_counter()
            log.write(f"section {name}")
            try:
                s = run()
                stopped = _interrupted_tunings(s)
                if stopped:  # a tuning that returned its best so far: Ctrl-C, not a result
                    raise _Stopped(stopped)
            except KeyboardInterrupt as exc:
                what = (getattr(exc, "what", "")
                        or (str(exc) if isinstance(exc, _Stopped) else ""))
                interrupted = name + (f", during the {what}" if what else "")
                if getattr(exc, "tuning", None) is not None:
                    cut_tuning = {getattr(exc, "key", what or name): exc.tuning}
                elif isinstance(exc, _Stopped):
                    cut_tuning = exc.tunings
                not_run = [n for n, _ in steps[i + 1:]]
                timings[name] = time.perf_counter() - t0
                log.write(f"interrupted in {interrupted}: writing the report of the sections "
                          "done so far")
                break
            except Exception as exc:  # a failing section must not abort the report
                errors.append((name, f"{type(exc).__name__}: {exc}"))
                log.write(f"section {name} failed: {exc}\n{traceback.format_exc()}")
            else:
                sections.append(s)
                paths.update(write_section(s, out))
            timings[name] = time.perf_counter() - t0
    finally:
        pool.close()
    for name, derive in (("distance", section_distance), ("findings", section_findings)):
        try:
            s = derive(sections)
        except Exception as exc:
            errors.append((name, f"{type(exc).__name__}: {exc}"))
        else:
            sections.append(s)
            paths.update(write_section(s, out))
    study = Study(cfg, out, tuple(sections), tuple(errors), timings, paths,
                  interrupted=interrupted, interrupted_tuning=cut_tuning, not_run=tuple(not_run))
    write_report(study)
    log.write(f"report written to {out / 'report.md'}"
              + (" (INTERRUPTED)" if interrupted else ""))
    return study


_LAST_READING_STEP = 2
"""Index in :func:`reproduce`'s steps of the last section with a reading study (5.3)."""


def _ignore_ctrl_c():
    """Initializer of the reading processes: Ctrl-C is the study's to handle (it
    cancels what is queued), not each worker's."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _ReadingPool:
    """The processes the reading studies of sections 5.1-5.3 score their readings in.

    Started on first use with as many processes as ``config.jobs`` (default:
    every core); none for one.  Each reading is a closed loop of its own
    structure, built on a core of its own.
    """

    def __init__(self, config: StudyConfig):
        self._n = config.jobs or os.cpu_count() or 1
        self._pool = None

    def get(self):
        """The executor, or None when the study runs on one core."""
        if self._pool is None and self._n > 1:
            self._pool = ProcessPoolExecutor(max_workers=self._n, initializer=_ignore_ctrl_c)
        return self._pool

    def close(self):
        """Stop the processes (queued readings are cancelled, running ones finish)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class _Stopped(KeyboardInterrupt):
    """A section returned with a tuning that Ctrl-C had stopped."""

    def __init__(self, tunings):
        self.tunings = dict(tunings)
        super().__init__(", ".join(f"{k} tuning" for k in self.tunings))


def _interrupted_tunings(section) -> dict:
    if hasattr(section, "tunings"):
        items = {f"{section.key}_{k}": v for k, v in section.tunings.items()}
    elif getattr(section, "tuning", None) is not None:
        items = {section.key: section.tuning}
    else:
        items = {}
    return {k: v for k, v in items.items() if getattr(v, "interrupted", False)}

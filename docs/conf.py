"""Sphinx configuration of the quadctl documentation.

Build (from the repository root)::

    pip install -e ".[docs]"
    python -m sphinx -W --keep-going -b html docs docs/_build/html

Environment variables
---------------------
QUADCTL_DOCS_OFFLINE
    ``1`` (the default) builds without network access: intersphinx only
    uses inventories found in ``docs/_intersphinx/<name>.inv`` (none are
    shipped), so references to numpy, scipy, python-control, CasADi and
    matplotlib render as plain text instead of links, and no fetch can fail
    (a failed intersphinx fetch is a warning, and ``-W`` turns warnings into
    errors).  ``QUADCTL_DOCS_OFFLINE=0`` fetches the inventories from the
    projects' sites (a local ``docs/_intersphinx/<name>.inv`` is tried
    first).
QUADCTL_MATHJAX
    URL or path of MathJax 3's ``tex-mml-chtml.js``.  Default: Sphinx's
    (a CDN), which needs network access *when the pages are viewed*; for
    offline viewing install MathJax locally (``npm install mathjax@3``) and
    pass ``file:///.../node_modules/mathjax/es5/tex-mml-chtml.js``.
QUADCTL_GALLERY_EXECUTE
    ``1`` (the default) runs every ``examples/plot_*.py`` and embeds its
    output and figures (about a minute with a warm compile cache);
    ``0`` renders the gallery pages without running the scripts (no
    figures).  ``python -m sphinx -D plot_gallery=0 ...`` does the same.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))  # document the checkout even without an install
sys.path.insert(0, str(HERE))  # gallery_order

import quadctl  # noqa: E402


def _flag(name: str, default: str) -> bool:
    value = os.environ.get(name, default).strip().lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off", ""):
        return False
    raise ValueError(f"{name} must be 0 or 1, got {os.environ[name]!r}")


OFFLINE = _flag("QUADCTL_DOCS_OFFLINE", "1")
GALLERY_EXECUTE = _flag("QUADCTL_GALLERY_EXECUTE", "1")

# -- project ------------------------------------------------------------------
project = "quadctl"
author = "quadctl developers"
copyright = "2024, quadctl developers"
release = quadctl.__version__
version = ".".join(release.split(".")[:2])

# -- general ------------------------------------------------------------------
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "matplotlib.sphinxext.plot_directive",
]
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 110)]
templates_path = ["_templates"]
exclude_patterns = ["_build", "README.md", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "sg_execution_times.rst"]
default_role = "py:obj"  # `name` in docstrings is a cross-reference (numpydoc style)
nitpicky = False  # third-party types are plain text when offline
primary_domain = "py"
pygments_style = "sphinx"
pygments_dark_style = "monokai"
math_number_all = False
if os.environ.get("QUADCTL_MATHJAX"):
    mathjax_path = os.environ["QUADCTL_MATHJAX"]

# -- autodoc / autosummary / numpydoc -----------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc sections carry the types
autodoc_inherit_docstrings = True
numpydoc_show_class_members = False  # the class template lists members itself
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
# numpydoc links parameter types; its default aliases point into the numpy and
# python inventories, so only when intersphinx is online
numpydoc_xref_param_type = not OFFLINE
numpydoc_xref_ignore = {"optional", "default", "of", "or", "and", "shape", "array_like", "callable", "to", "with", "a", "the", "one", "each", "any"}
numpydoc_xref_aliases = {
    "QuadrotorModel": "quadctl.QuadrotorModel", "QuadrotorParams": "quadctl.QuadrotorParams",
    "Scenario": "quadctl.Scenario", "SimulationResult": "quadctl.SimulationResult",
    "StepInfo": "quadctl.StepInfo", "Table": "quadctl.Table", "Cost": "quadctl.Cost",
    "Controller": "quadctl.Controller", "Gains": "quadctl.Gains", "PID": "quadctl.PID",
    "PIDGains": "quadctl.PIDGains", "OptimizeResult": "quadctl.OptimizeResult",
    "TuningResult": "quadctl.TuningResult", "GainSpace": "quadctl.GainSpace",
    "LoopReport": "quadctl.LoopReport", "ControlLaw": "quadctl.ControlLaw",
    "Reference": "quadctl.Reference", "Disturbance": "quadctl.Disturbance",
}

# -- intersphinx (offline by default) ------------------------------------------
_INVENTORIES = {
    "python": "https://docs.python.org/3",
    "numpy": "https://numpy.org/doc/stable",
    "scipy": "https://docs.scipy.org/doc/scipy",
    "control": "https://python-control.readthedocs.io/en/stable",
    "casadi": "https://web.casadi.org/python-api",
    "matplotlib": "https://matplotlib.org/stable",
}
intersphinx_mapping = {}
for _name, _url in _INVENTORIES.items():
    _local = HERE / "_intersphinx" / f"{_name}.inv"
    if OFFLINE:
        if _local.is_file():
            intersphinx_mapping[_name] = (_url, str(_local))
    else:
        intersphinx_mapping[_name] = (_url, (str(_local), None) if _local.is_file() else None)
intersphinx_timeout = 10
# never let a bare :ref: or :doc: fall through to another project
intersphinx_disabled_reftypes = ["*:doc", "std:label"]

# -- sphinx-gallery -------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": os.environ.get("QUADCTL_GALLERY_PATTERN", r"/plot_"),
    "ignore_pattern": r"__init__\.py",
    "plot_gallery": "True" if GALLERY_EXECUTE else "False",
    "download_all_examples": False,
    "within_subsection_order": "gallery_order.ExampleOrder",
    "doc_module": ("quadctl",),
    "backreferences_dir": "api/generated/backreferences",
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "min_reported_time": 1,
    "show_memory": False,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
}

# -- HTML -----------------------------------------------------------------------
html_theme = "furo"
html_title = f"quadctl {release}"
html_static_path = ["_static"]
html_css_files = ["quadctl.css"]
html_theme_options = {
    "source_repository": "",
    "navigation_with_keys": True,
}
html_show_sourcelink = False

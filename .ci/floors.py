"""Print pip requirements pinning each dependency floor of pyproject.toml.

``name>=X.Y`` becomes ``name==X.Y.*`` (the oldest allowed series, its latest
patch release) and ``name>=X.Y.Z`` becomes ``name==X.Y.Z``; the runtime
dependencies and the ``test`` extra are read.  Used by ``.ci/run`` to run the
test suite on the oldest versions the project declares.
"""

import re
import sys
import tomllib
from pathlib import Path

meta = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
reqs = list(meta["dependencies"]) + list(meta.get("optional-dependencies", {}).get("test", []))
out = []
for r in reqs:
    m = re.fullmatch(r"\s*([A-Za-z0-9_.\-\[\]]+)\s*>=\s*([0-9][0-9.]*)\s*", r)
    if not m:
        sys.exit(f"floors: cannot read a '>=' floor from {r!r}")
    name, ver = m.groups()
    out.append(f"{name}=={ver}.*" if ver.count(".") == 1 else f"{name}=={ver}")
print(" ".join(out))

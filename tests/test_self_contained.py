"""A clone is whole: nothing committed reads, cites or links anything outside the repository.

* ``test_no_outside_references``: no tracked source, config or note names a file that a
  reader of the repository does not have.
* ``test_data_files_parse_and_are_documented``: every file of data/ reads with
  ``sph2d.analysis.read_csv``, starts with its source lines and is described in data/README.md.
* ``test_clone_without_shared``: the tracked files, copied to a folder with nothing beside
  it, pass the tests that read the reference data and run a book chapter there.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sph2d import analysis

ROOT = Path(__file__).resolve().parents[1]

#: names of things outside the repository (a design file by its name, the folder beside the
#: checkout with its data and paper) and issue numbers, which a reader of a clone cannot
#: see: cite the paper's section or equation, a book chapter or a note in docs/ instead.
#: (Spelt so that this file does not match itself.)
OUTSIDE = re.compile(r"\bDES" r"IGN\b|\.\./shared|shared[/]data|shared[/]paper|(?i:issue \d+)")
SCANNED = re.compile(r"(\.py|\.toml|\.md|(^|/)Makefile)$")

#: the tests run in the copy: every test that reads a data file, cheapest first, and the
#: cheapest book chapter in fast mode (through tests/test_book.py, as make test runs it)
IN_COPY = [
    "tests/test_analysis.py",
    "tests/test_self_contained.py::test_data_files_parse_and_are_documented",
    "tests/test_self_contained.py::test_buchner_p1_pressure_is_the_impact_record",
    "tests/test_cases.py::test_martin_moyce_front",
    "tests/test_book.py::test_chapter_runs[00_introduction]",
]


def _tracked() -> list[str]:
    """The tracked files of this checkout (git ls-files), or skip without git or a checkout."""
    if shutil.which("git") is None:
        pytest.skip("git is not available: the tracked files cannot be listed")
    r = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True)
    if r.returncode != 0 or not r.stdout:
        pytest.skip(f"{ROOT} is not a git checkout: {r.stderr.decode().strip()[:200]}")
    return [p for p in r.stdout.decode().split("\0") if p and (ROOT / p).is_file()]


def test_no_outside_references():
    hits = []
    for rel in _tracked():
        if not SCANNED.search(rel):
            continue
        for n, line in enumerate((ROOT / rel).read_text(encoding="utf-8").splitlines(), 1):
            if OUTSIDE.search(line):
                hits.append(f"{rel}:{n}: {line.strip()[:120]}")
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


def test_data_files_parse_and_are_documented():
    """Each data/*.csv: '#' source lines first, then a header and at least 5 rows with finite
    numbers in every column that is not a label (a blank field is a missing value); each
    file and each of its columns is named in data/README.md; analysis.DATA is this folder."""
    data = ROOT / "data"
    assert analysis.DATA.resolve() == data.resolve(), analysis.DATA
    readme = (data / "README.md").read_text(encoding="utf-8")
    named = {w.strip() for span in re.findall(r"`([^`]+)`", readme) for w in span.split(",")}
    files = sorted(data.glob("*.csv"))
    assert len(files) >= 8, files
    for f in files:
        lines = f.read_text(encoding="utf-8").splitlines()
        assert lines[0].startswith("#"), f"{f.name}: no source line first"
        assert f.name in named, f"{f.name} is not described in data/README.md"
        header = next(ln for ln in lines if ln.strip() and not ln.startswith("#")).split(",")
        missing = [h.strip() for h in header if h.strip() not in named]
        assert not missing, f"{f.name}: columns {missing} not described in data/README.md"
        if f.name.startswith("KO1996"):        # a label column first: its own reader
            for series in ("KO_exp", "KO_MPS"):
                T, Z = analysis.koshizuka_oka_front(series)
                assert len(T) >= 5 and np.isfinite(T).all() and np.isfinite(Z).all(), series
            continue
        for name, v in analysis.read_csv(f).items():
            assert len(v) >= 5 and np.isfinite(v).any(), (f.name, name)


def test_buchner_p1_pressure_is_the_impact_record():
    """Buchner's P1 in the scalings of its header: the wall is dry until the surge arrives
    (t sqrt(g/H) ~ 2.0-2.3, the front crossing the 3.37H of dry floor at about 2 sqrt(gH)),
    then loaded by a water layer thinner than the initial column (p below rho0 g H but for
    the plunging-wave peak, under 1). In Pa or in seconds these bounds fail by far."""
    t, p = analysis.buchner_p1_pressure()
    assert (np.diff(t) > 0).all() and 1.9 < t[0] < 2.2 and t[-1] > 7
    assert np.abs(p[t < 2.3]).max() < 0.05
    late = (t > 3) & (t < 7)
    assert 0.3 < np.median(p[late]) < 0.8 and p.max() < 1.0


def _points_outside(value: str) -> bool:
    """Whether an environment value names a folder called "shared" (the one beside this
    checkout included); a path list is split on os.pathsep."""
    return any("shared" in Path(v).parts for v in value.split(os.pathsep) if v.startswith("/"))


def _clean_env(copy: Path) -> dict[str, str]:
    """This process's environment without anything that could lead outside the copy: no
    SPH_DATA (an old data override), no variable naming a "shared" folder, and PYTHONPATH =
    the copy alone."""
    env = {k: v for k, v in os.environ.items() if k != "SPH_DATA" and not _points_outside(v)}
    # one numba thread: the results do not depend on it (the fast backend's gathers are
    # thread-independent), and on busy cores its spinning threads cost several times the CPU
    env.update(PYTHONPATH=str(copy), MPLBACKEND="Agg", NUMBA_NUM_THREADS="1")
    return env


def test_clone_without_shared(tmp_path):
    files = _tracked()
    copy = tmp_path / "clone"
    for rel in files:
        (copy / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, copy / rel)          # keeps mtimes: numba's cache stays valid
    # numba's compiled cache (a build product, no data): without it the copy recompiles the
    # kernels, minutes of CPU. Its index is keyed by the source's mtime and size, not its path.
    for nb in ROOT.glob("sph_*/__pycache__/*.nb[ic]"):
        dst = copy / nb.relative_to(ROOT)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(nb, dst)
    assert not (copy.parent / "shared").exists() and not (copy / "shared").exists()
    assert (copy / "data" / "README.md").is_file(), "data/ is not tracked"
    env = _clean_env(copy)
    assert not [k for k, v in env.items() if _points_outside(v)]

    # the copy imports its own packages and reads its own data/, not this checkout's
    probe = ("import sph_ref, sph_fast, sph2d.analysis as a; "
             "print(sph_ref.__file__, sph_fast.__file__, a.__file__, a.DATA, sep='\\n')")
    r = subprocess.run([sys.executable, "-c", probe], cwd=copy, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    for path in r.stdout.split():
        assert Path(path).resolve().is_relative_to(copy.resolve()), (path, copy)

    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "--durations=5", *IN_COPY],
                       cwd=copy, env=env, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    assert r.returncode == 0, f"in the copy ({wall:.0f} s):\n{r.stdout[-4000:]}\n{r.stderr[-2000:]}"
    print(f"in the copy: {wall:.1f} s\n{r.stdout[-1500:]}")   # shown with -s or -rP
    summary = r.stdout.strip().splitlines()[-1]
    m = re.search(r"(\d+) passed", summary)
    assert m and int(m.group(1)) >= len(IN_COPY), summary
    assert not re.search(r"skipped|deselected|xfail|xpass|error", summary), summary

"""What the docs say the command line does, against what it does: output directories git ignores,
the domain ids runs and tests use, the note for an id whose ports may be taken."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from conftest import LAUNCH, PY, ROOT

from fxts_ros import domain as domains

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _ignored_dirs() -> set[str]:
    lines = (ROOT / ".gitignore").read_text().splitlines()
    return {ln.strip().rstrip("/") for ln in lines if ln.strip().endswith("/") and not ln.startswith("#")}


def test_every_documented_output_directory_is_one_git_ignores() -> None:
    ignored = _ignored_dirs()
    outs = []
    for doc in DOCS:
        for line in doc.read_text().splitlines():
            if "launch.py" in line:
                outs += [(doc.name, m) for m in re.findall(r"--out (\S+)", line)
                         if not re.fullmatch(r"[A-Z_\[\]]+", m)]  # not a placeholder such as DIR
    assert len(outs) >= 5, outs
    stray = [(doc, out) for doc, out in outs if Path(out).parts[0] not in ignored]
    assert stray == [], f"documented --out outside {sorted(ignored)}: {stray}"


def test_sweeps_default_output_directory_is_one_git_ignores() -> None:
    cp = subprocess.run([PY, LAUNCH, "sweep", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert cp.returncode == 0, cp.stderr
    default = re.search(r"--out OUT\s+where sweep\.json.*?\(default: (\S+?)\)", " ".join(cp.stdout.split()))
    assert default, cp.stdout
    assert Path(default.group(1)).parts[0] in _ignored_dirs(), default.group(1)


def test_the_domain_ids_reliability_md_names_are_the_ones_runs_and_tests_use() -> None:
    text = " ".join((ROOT / "docs" / "reliability.md").read_text().split())
    picked = re.search(r"`launch.py run` takes the first free id in (\d+)-(\d+)", text)
    assert picked and range(int(picked.group(1)), int(picked.group(2)) + 1) == domains.DOMAIN_IDS, text
    risky = re.search(r"ids (\d+)-(\d+) can collide with ephemeral ports", text)
    assert risky and range(int(risky.group(1)), int(risky.group(2)) + 1) == getattr(domains, "EPHEMERAL_PORT_IDS", None)
    named = re.search(r"must name an id before the run starts take one from (\d+)-(\d+)", text)
    support = (ROOT / "tests" / "reliability" / "rel_support.py").read_text()
    assert named and f"range({named.group(1)}, {int(named.group(2)) + 1})" in support


def test_a_run_on_an_id_in_the_ephemeral_port_range_says_so(tmp_path: Path) -> None:
    for domain in range(102, 215):  # one nobody holds now, in the range whose ports Linux may hand out
        try:
            with domains.reserve_domain_id(domain):
                break
        except RuntimeError:
            continue
    cp = subprocess.run([PY, LAUNCH, "run", "--scenario", "paper1", "--out", tmp_path / "r", "--duration", "0.05",
                         "--no-plots", "--quiet", "--domain-id", str(domain)], cwd=ROOT, capture_output=True,
                        text=True, timeout=180)
    assert cp.returncode == 0, cp.stderr
    assert (f"[launch] note: the DDS ports of domain id {domain} lie in Linux's ephemeral port range"
            in cp.stdout), cp.stdout

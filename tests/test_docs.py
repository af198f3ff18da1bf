"""The repository stands on its own: its theory and record documents are inside it, every
section reference points at a section that exists, and the documents' examples are valid.
"""
import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
THEORY = ROOT / "docs" / "theory.md"

# Spelled in pieces, so that this file does not match its own search.
FORBIDDEN = ["../" + "shared", "shared/" + "THEORY", "THEORY" + ".md", "RUN_" + "RECORD",
             "THEORY" + " §"]

# "docs/theory.md §4", "theory §4", "[`theory.md`](theory.md) §10", with lists and
# ranges: "§4, §8", "§2–§3", "§8–§10"
_SEC = r"§\d+(?:\.\d+)?"
CITATION = re.compile(r"theory(?:\.md)?(?:`?\]\([^)\s]*\))?\s+(" + _SEC +
                      r"(?:\s*(?:–|-|,|and|or)\s*" + _SEC + r")*)", re.IGNORECASE)
HEADING = re.compile(r"^#{2,6}\s+(\d+(?:\.\d+)?)\.?\s+(.+)$", re.MULTILINE)

# The sections keep the numbers and topics the repository has always cited them by.
TOPICS = {1: "Units and frames", 2: "Geometry", 3: "Misalignment bounds", 4: "Contact states",
          5: "friction", 6: "Error reduction", 7: "velocity metric", 8: "Extremals",
          9: "admittance", 10: "optimisation problems", 11: "sweep", 12: "findings"}


def _files():
    """Every file of the repository: tracked, plus new files not ignored."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, capture_output=True, check=True).stdout
    files = [ROOT / p for p in out.decode().split("\0") if p]
    return [f for f in files if f.is_file()]


@pytest.fixture(scope="module")
def texts():
    """(path, text) of every file that decodes as UTF-8 (binary files are skipped here and
    searched as bytes in the test that needs them)."""
    out = []
    for f in _files():
        try:
            out.append((f, f.read_text(encoding="utf-8")))
        except UnicodeDecodeError:
            continue
    return out


def _sections():
    return {m.group(1): m.group(2) for m in HEADING.finditer(THEORY.read_text(encoding="utf-8"))}


def _cited(group: str):
    """Section numbers in a citation group, ranges expanded ("§8–§10" → 8, 9, 10)."""
    nums = re.findall(r"§(\d+(?:\.\d+)?)", group)
    out = set(nums)
    for a, b in re.findall(r"§(\d+)\s*[–-]\s*§(\d+)", group):
        out |= {str(k) for k in range(int(a), int(b) + 1)}
    return out


def test_nothing_refers_outside_the_repository():
    hits = []
    for f in _files():
        data = f.read_bytes()
        for word in FORBIDDEN:
            if word.encode() in data:
                for n, line in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
                    if word in line:
                        hits.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:90]}")
    assert not hits, f"{len(hits)} references to documents outside the repository:\n" + \
        "\n".join(hits)


def test_theory_keeps_the_cited_section_numbers():
    secs = _sections()
    for n, topic in TOPICS.items():
        assert str(n) in secs, f"docs/theory.md has no section {n}"
        assert topic.lower() in secs[str(n)].lower(), (n, secs[str(n)])
    top = sorted(int(k) for k in secs if "." not in k)
    assert top == list(range(1, len(top) + 1)), f"top-level sections not consecutive: {top}"


def test_every_cited_section_exists(texts):
    secs = set(_sections())
    missing, n_cited = [], 0
    for f, text in texts:
        for m in CITATION.finditer(text):
            for s in _cited(m.group(1)):
                n_cited += 1
                if s not in secs:
                    line = text.count("\n", 0, m.start()) + 1
                    missing.append(f"{f.relative_to(ROOT)}:{line}: §{s} ({m.group(0)!r})")
    assert n_cited > 50, f"only {n_cited} citations found: is the pattern still right?"
    assert not missing, "citations of sections docs/theory.md does not have:\n" + "\n".join(missing)


def test_theory_cross_references_exist():
    """Inside docs/theory.md a bare §n is one of its own sections (the thesis's sections are
    always cited as "thesis §n")."""
    text = THEORY.read_text(encoding="utf-8")
    secs = set(_sections())
    refs = set()
    for m in re.finditer(r"(thesis(?:'s)?\s+)?(§\d+(?:\.\d+)*(?:\s*[–-]\s*§\d+)?)", text):
        if not m.group(1):
            refs |= _cited(m.group(2))
    assert len(refs) > 10
    assert refs <= secs, f"docs/theory.md cites its own missing sections {sorted(refs - secs)}"


def test_local_links_in_the_documents_resolve():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    bad = []
    for d in docs:
        for target in re.findall(r"\]\(([^)\s]+)\)", d.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+://", target) or target.startswith("#"):
                continue
            path = (d.parent / target.split("#")[0]).resolve()
            if not path.exists():
                bad.append(f"{d.relative_to(ROOT)} → {target}")
    assert not bad, bad


def test_the_documented_record_example_is_valid():
    from admlib.records import check_record
    text = (ROOT / "docs" / "run-record.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```json\n(.*?)```", text, re.DOTALL)
    assert blocks
    rec = json.loads(blocks[0])
    assert check_record(rec) is rec


def test_citation_file_names_the_thesis():
    import yaml
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert cff["title"] and cff["message"] and cff["authors"]
    (thesis,) = [r for r in cff["references"] if r["type"] == "thesis"]
    assert thesis["title"] == "Admittance Selection for Force-Guided Assembly with Optimal Motion"
    assert thesis["authors"] == [{"family-names": "Rodriguez Anton", "given-names": "Fernando"}]
    assert thesis["year"] == 2013
    assert thesis["institution"]["name"] == "Marquette University"


def test_documents_hold_no_control_characters():
    """A stray tab or backspace (a "\\theta" or "\\bigl" written through an escaping
    string) silently breaks the Markdown math."""
    for d in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = d.read_text(encoding="utf-8")
        bad = sorted({repr(c) for c in text if ord(c) < 32 and c != "\n"})
        assert not bad, f"{d.relative_to(ROOT)}: {bad}"

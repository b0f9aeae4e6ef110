"""The method is written down in the repository, every reference into it resolves, and CI runs the README's
test command."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
METHOD = ROOT / "docs" / "method.md"
SOURCES = [*ROOT.glob("mag/**/*.py"), *ROOT.glob("tests/*.py"), *ROOT.glob("*.md"), *ROOT.glob("*/README.md"),
           *ROOT.glob("docs/*.md"),
           *ROOT.glob("notebooks/*.ipynb"), *ROOT.glob("robots/*"), *ROOT.glob("objects/*.yaml"),
           *ROOT.glob("tasks/*.yaml"), *ROOT.glob("scenes/*.yaml")]


def anchors() -> set[str]:
    """GitHub-style anchors of the ## and ### headings of docs/method.md."""
    out = set()
    for line in METHOD.read_text(encoding="utf-8").splitlines():
        if line.startswith("## ") or line.startswith("### "):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"[^a-z0-9 -]", "", title).replace(" ", "-"))
    return out


def test_every_method_reference_resolves():
    """Each `docs/method.md#anchor` in code, tests, READMEs, notebooks and data files names a heading."""
    known = anchors()
    cited = {}
    for path in SOURCES:
        if path.is_file() and path != Path(__file__):
            for anchor in re.findall(r"docs/method\.md#([a-z0-9-]+)", path.read_text(encoding="utf-8")):
                cited.setdefault(anchor, path.relative_to(ROOT))
    assert cited, "no references found"
    missing = {a: str(p) for a, p in cited.items() if a not in known}
    assert not missing, missing


def test_no_reference_to_a_contract_outside_the_repository():
    """Nothing points to MAG_SPEC.md, a file that is not in the repository."""
    offenders = [str(p.relative_to(ROOT)) for p in SOURCES if p.is_file() and p != Path(__file__)
                 and "MAG_SPEC" in p.read_text(encoding="utf-8")]
    assert not offenders


def test_ci_runs_the_readme_test_command():
    """.ci/run runs exactly the README's second command (ruff, mypy, then pytest)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = readme.split("```bash\n")[2].split("\n```")[0].strip()
    assert "ruff check ." in command and "mypy mag" in command and command.endswith("python -m pytest")
    assert command in (ROOT / ".ci" / "run").read_text(encoding="utf-8")

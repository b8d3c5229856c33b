"""The README is a short front door, the manual in docs/ is linked correctly, docs/cli.md is the CLI's
own --help, and the README's test command is the one CI runs. Fast: no SUMO."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
MAX_README_LINES = 250
#: ``[text](target)``, also images; the text may hold backticks but no brackets.
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$")


def _cli_reference():
    spec = importlib.util.spec_from_file_location("cli_reference", ROOT / "tools" / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks (their ``#`` comments are no headings, links no links)."""
    lines, fence = [], None
    for line in text.splitlines():
        stripped = line.lstrip()
        marker = stripped[:3]
        if marker in ("```", "~~~"):
            if fence is None:
                fence = marker
            elif marker == fence:
                fence = None
            continue
        if fence is None:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading: its text
    text = re.sub(r"[^\w\- ]", "", text.lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file, duplicates numbered as GitHub does (``-1``, ...)."""
    seen: dict[str, int] = {}
    found = set()
    for line in _prose_lines(path.read_text(encoding="utf-8")):
        match = HEADING.match(line)
        if match is None:
            continue
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def test_slug_is_githubs():
    assert slug("The fail-safe shield and SUMO's own safety (beyond the paper)") == (
        "the-fail-safe-shield-and-sumos-own-safety-beyond-the-paper"
    )
    assert slug("Resets, and HighwayEnv side by side") == "resets-and-highwayenv-side-by-side"
    assert slug("`ttc-sumo run`") == "ttc-sumo-run"
    assert slug("What is here") == "what-is-here"


def test_cli_reference_is_up_to_date():
    ref = _cli_reference()
    made = ref.generated_with(ref.OUT.read_text(encoding="utf-8")) if ref.OUT.exists() else None
    if made is not None and made != ref.python_version():
        pytest.skip(f"docs/cli.md was made with Python {made}; argparse lays help out differently on this one")
    message = ref.check()
    assert message is None, message


def test_cli_reference_lists_every_subcommand():
    ref = _cli_reference()
    text = ref.render()
    from ttc_sumo_cli.main import build_parser

    for name in ref._subcommands(build_parser()):
        assert f"\n## ttc-sumo {name}\n\n```text\nusage: ttc-sumo {name}" in text, name


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}): move detail into docs/"


@pytest.mark.parametrize("doc", [README, *DOCS], ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc):
    broken = []
    for line in _prose_lines(doc.read_text(encoding="utf-8")):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            file = (doc.parent / path).resolve() if path else doc
            if not file.exists():
                broken.append(f"{target}: no such file")
            elif anchor and file.suffix == ".md" and anchor not in anchors(file):
                broken.append(f"{target}: no heading #{anchor} in {file.relative_to(ROOT)}")
    assert not broken, f"{doc.relative_to(ROOT)}: " + "; ".join(broken)


def test_readme_test_command_is_cis():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    cmd = re.search(r"^cmd='(.*)'$", ci, re.MULTILINE)
    assert cmd is not None, ".ci/run has no cmd='...' line"
    lines = README.read_text(encoding="utf-8").splitlines()
    assert "<!-- test-command -->" in lines, "README.md lost its <!-- test-command --> marker"
    at = lines.index("<!-- test-command -->")
    assert lines[at + 1] == "```bash", "the marker must be followed by a ```bash block"
    assert lines[at + 2] == cmd.group(1), "README's test command differs from .ci/run's"


def _script(name: str, path: Path) -> ModuleType:
    """A script as a module, registered in ``sys.modules`` as importing it would (its dataclasses
    look their module up there)."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_the_heldout_table_is_made_from_its_result_files():
    table = _script("heldout_table", ROOT / "scripts" / "heldout" / "table.py")
    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert table.section() in doc, "docs/results.md's held-out table is stale: python scripts/heldout/table.py --write"
    assert table.table().count("\n") >= 3  # header, rule and at least one evaluation


def test_the_readme_results_table_is_made_from_the_study_files():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    doc = (ROOT / "README.md").read_text(encoding="utf-8")
    found = table.groups()  # the study's files, read once for every section below (as --write does)
    assert table.section(found=found) in doc, "README.md's results table is stale: scripts/study/table.py --write"
    assert table.table(found).count("\n") >= 3  # header, rule and at least one row
    results = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    stale = "docs/results.md's {} are stale: table.py --write"
    assert table.changed_section(found=found) in results, stale.format("what-changed table")
    assert table.paired_section(found=found) in results, stale.format("paired differences")
    assert table.changed_table(found).count("\n") >= 3


def test_the_study_table_pairs_the_papers_claim_by_hand():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")

    def run(arrivals: list[float], seeds: list[int]) -> dict[str, np.ndarray]:
        z = np.zeros(len(seeds))
        return {
            "seed": np.array(seeds),
            "arrivals": np.array(arrivals),
            "collisions": 4.0 - np.array(arrivals),
            "missed": z,
            "mean_speed": z + 20.0,
        }

    ttc = table.Group("simple", "ttc", "TTC", [run([1.0, 3.0, 2.0], [7, 5, 6])], {"c"})
    scs = table.Group("simple", "ttc_scs", "TTC + SCS", [run([4.0, 3.0], [5, 6])], {"c"})
    rows = table.paired_table([ttc, scs]).splitlines()[2:]
    # no baseline here: only the contrast, on the episodes both ran (seed 5: 4 - 3, seed 6: 3 - 2)
    cells = "+1.00 (+1.00 to +1.00) | -1.00 (-1.00 to -1.00) | +0.00 (+0.00 to +0.00) | +0.0 (+0.0 to +0.0)"
    # and the one SCS run (3.5 arrivals on them) beats the one TTC run (2.5) on every draw
    assert rows == [f"| simple | TTC + SCS | TTC | 2 | {cells} | 1.00 (1.00 to 1.00) |"]


def test_the_study_table_says_what_changed_against_the_first_published_means(tmp_path, monkeypatch):
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    assert [table.verdict(x, 1.0, 2.0) for x in (1.0, 2.0, 0.9, 2.1)] == ["holds", "holds", "higher now", "lower now"]
    (tmp_path / "ablation_simple_final.csv").write_text(
        "group,seeds,arrivals,collisions,mean_speed\nttc,10,3.5,0.5,20.0\nkinematic,10,1,1,1\n"
    )
    monkeypatch.setattr(table, "FIRST_PUBLISHED", tmp_path / "ablation_{task}_final.csv")
    one = {"arrivals": np.array([3.0, 3.0]), "collisions": np.array([0.5, 0.5]), "mean_speed": np.array([20.0, 20.0])}
    ttc = table.Group("simple", "ttc", "TTC", [one, one], {"c"})
    rows = table.changed_table([ttc, table.Group("simple", "ttc_scs", "SCS", [one], {"c"})]).splitlines()[2:]
    # only ttc has a first-published row; every run gives 3.0 arrivals, so the interval is [3, 3]
    assert rows == [
        "| simple | TTC | 10 / 2 | 3.50 → 3.00 (3.00–3.00): lower now | 0.50 → 0.50 (0.50–0.50): holds "
        "| 20.0 → 20.0 (20.0–20.0): holds |"
    ]


def test_the_observation_layer_table_by_hand():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert table.observation_section() in doc, "docs/results.md's observation table is stale: table.py --write"
    one = {"arrivals": np.array([3.0, 4.0]), "collisions": np.array([1.0, 0.0]), "missed": np.zeros(2)}
    two = {"arrivals": np.array([4.0, 4.0]), "collisions": np.zeros(2), "missed": np.zeros(2)}
    runs = [dict(one, mean_speed=np.array([20.0, 22.0])), dict(two, mean_speed=np.array([24.0, 24.0]))]
    rows = table.observation_layer_table([table.Group("simple", "ttc_goal", "", runs, set())]).splitlines()
    # the mean over runs of each run's mean: arrivals (3.5 + 4) / 2, crashes (0.5 + 0) / 2, speed (21 + 24) / 2
    assert rows[2] == "| simple | – | 3.75 / 0.25 / 0.00 / 22.5 (2) | – | – | – | – |"


def test_the_threshold_sweep_table_is_made_from_its_files():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert table.threshold_section() in doc, "docs/results.md's sweep is stale: python scripts/study/table.py --write"


def test_the_shield_total_pools_only_trained_shield_runs_by_hand():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")

    def run(n: int, crashed: float) -> dict[str, np.ndarray]:
        return {
            "arrivals": np.ones(n),
            "collisions": np.array([crashed] + [0.0] * (n - 1)),
            "invariant_violations": np.zeros(n),
        }

    found = [
        table.Group("simple", "ttc_goal_shield", "", [run(3, 0.0), run(2, 0.0)], set()),  # 5 episodes x 4 AVs
        table.Group("hard", "ttc_goal_yield_slow", "", [run(2, 1.0)], set()),  # 2 x 8 AVs, one crash
        table.Group("hard", "ttc_scs", "", [run(9, 5.0)], set()),  # not a shield: left out
        table.Group("hard", "shipped:ttc_goal_shield", "", [run(9, 5.0)], set()),  # no training run: left out
    ]
    line = table.shield_total(found)
    assert line.startswith(
        "Under the shield layers, 3 trained runs: 1 crashed AVs and 0 invariant violations in 36 AV-episodes"
    )


def test_the_reference_table_is_made_from_its_files():
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    doc = (ROOT / "docs" / "safety.md").read_text(encoding="utf-8")
    assert table.reference_section() in doc, (
        "docs/safety.md's references are stale: python scripts/study/table.py --write"
    )


def test_the_reference_table_counts_crashes_by_hand_and_skips_what_is_under_way(tmp_path):
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    _evaluation(tmp_path / "study" / "references" / "hard" / "random_shield", [(5, 2.0, 0.0), (6, 4.0, 0.0)])
    _evaluation(tmp_path / "study" / "references" / "hard" / "idle_scs", [(5, 0.0, 3.0), (6, 0.0, 1.0)])
    _evaluation(tmp_path / "study" / "references" / "hard" / "idle_none", [(5, 0.0, 8.0)], status="running")
    _evaluation(tmp_path / "heldout" / "simple_sumo_driver", [(5, 4.0, 0.0)])
    found = table.reference_rows(tmp_path / "study", tmp_path / "heldout")
    assert [(t, p, layer) for t, p, layer, _ in found] == [
        ("simple", "sumo", "none (SUMO drives)"),
        ("hard", "random", "shield"),
        ("hard", "idle", "scs"),
    ]
    rows = table.reference_table(found).splitlines()[2:]
    # idle + SCS on hard: 4 crashed AVs in 2 episodes of 8 AVs; random + shield: 0 in 16
    assert (
        rows[2].startswith("| hard | idle | scs | 2 | 0.00 (0.00–0.00) | 4 (≤ ") and "| 20.0 (20.0–20.0) |" in rows[2]
    )
    bound = table.percent(table.binomial_upper(0, 16))
    assert rows[1].startswith(f"| hard | random | shield | 2 | 3.00 (2.00–4.00) | 0 (≤ {bound}) |")


def test_the_reference_table_knows_every_evaluation_the_script_makes(tmp_path):
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    script = (ROOT / "scripts" / "study" / "references.sh").read_text()
    loops = dict(re.findall(r"for (policy|layer) in ([\w -]+); do", script))
    assert tuple(loops["policy"].split()) == table.REF_POLICIES
    assert tuple(loops["layer"].split()) == table.REF_LAYERS
    (tmp_path / "study" / "references" / "hard" / "random_scs-brake").mkdir(parents=True)
    with pytest.raises(ValueError, match="random_scs-brake not in REF_POLICIES x REF_LAYERS"):
        table.reference_rows(tmp_path / "study", tmp_path / "heldout")


def _evaluation(out: Path, rows: list[tuple[int, float, float]], status: str = "ok") -> None:
    """A held-out evaluation of (seed, arrivals, collisions) episodes, as ``ttc-sumo heldout`` writes it."""
    out.mkdir(parents=True)
    head = "status,seed,arrivals,collisions,missed,timeouts,mean_speed,interventions,fallbacks,invariant_violations\n"
    body = "".join(f"ok,{s},{a},{c},0,0,20.0,1,0,0\n" for s, a, c in rows)
    (out / "episodes.csv").write_text(head + body)
    (out / "summary.json").write_text(f'{{"status": "{status}", "provenance": {{"commit": "abcdef0123"}}}}')


def test_the_threshold_sweep_falls_back_on_the_ablation_for_the_default_and_pairs_by_hand(tmp_path):
    table = _script("study_table", ROOT / "scripts" / "study" / "table.py")
    assert table.DEFAULT_THRESHOLD == 3.0  # the paper's, and the ablation's TTC + SCS runs'
    _evaluation(tmp_path / "thresholds" / "hard" / "t1" / "seed_0", [(5, 8.0, 0.0), (6, 6.0, 1.0)])
    _evaluation(tmp_path / "thresholds" / "hard" / "t9" / "seed_0", [(5, 1.0, 1.0)], status="running")
    (tmp_path / "thresholds" / "hard" / "tall").mkdir()  # not a threshold: ignored
    _evaluation(tmp_path / "hard" / "ttc_scs" / "seed_0", [(5, 7.0, 0.0), (6, 4.0, 2.0), (7, 8.0, 0.0)])
    _evaluation(tmp_path / "hard" / "ttc_scs" / "seed_1", [(6, 6.0, 1.0), (5, 7.0, 0.0)])
    _evaluation(tmp_path / "hard" / "ttc" / "seed_0", [(6, 5.0, 1.0), (5, 8.0, 0.0)])  # no SCS
    found = table.threshold_groups(tmp_path)
    # t9's evaluation is under way, so only t1 and the default (from the ablation's two runs)
    assert [(g.name, len(g.runs)) for g in found] == [("t1", 1), ("t3", 2)]
    assert found[1].label == "SCS threshold 3 s (default; the ablation's TTC + SCS runs)"
    text = table.threshold_tables(found, table.without_scs(tmp_path, found))
    assert "Fewest crashed AVs per episode: hard: SCS threshold 1 s (0.50)." in text
    # paired on seeds 5 and 6: t1 - run 0 = (+1, +2) arrivals, t1 - run 1 = (+1, 0); crashed AVs
    # t1 (0, 1) against run 0's (0, 2) and run 1's (1, 0): -0.25
    minus = "SCS threshold 3 s (default; the ablation's TTC + SCS runs)"
    pair = next(line for line in text.splitlines() if line.startswith(f"| hard | SCS threshold 1 s | {minus} |"))
    cells = pair.split(" | ")
    assert cells[3] == "2" and cells[4].startswith("+1.00 (") and cells[5].startswith("-0.25 (")
    # and each threshold minus TTC without the SCS: t1 (8, 6) against (8, 5) arrivals, (0, 1) crashes both
    no_scs = next(line for line in text.splitlines() if line.startswith("| hard | SCS threshold 1 s | PPO, TTC |"))
    cells = no_scs.split(" | ")
    assert cells[3] == "2" and cells[4].startswith("+0.50 (") and cells[5].startswith("+0.00 (")

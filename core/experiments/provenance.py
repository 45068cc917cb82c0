"""Where a report's runs came from: the source commits and package versions they recorded.

Every run's ``summary.json`` records ``versions`` (the packages and ``git_commit``, the
source tree, ``+dirty`` when it had uncommitted changes). A report pools runs by their
options; runs made by two versions of the code with the same options land in one group,
and their mean then mixes two algorithms. :func:`provenance_markdown` lists the commits
and versions of the report's runs and names every group whose runs come from more than
one commit; :func:`commits_cell` is the ``source_commits`` cell of ``report.csv``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Protocol

#: the commit a run recorded no source commit for (written before it was recorded)
UNKNOWN = "unknown"
#: characters of a commit hash shown (the ``+dirty`` mark is kept)
SHORT = 10


class _Run(Protocol):
    commit: str
    versions: dict[str, str]


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def short_commit(commit: str) -> str:
    """``commit`` cut to :data:`SHORT` hex digits, its ``+dirty`` mark kept."""
    head, plus, rest = commit.partition("+")
    return head[:SHORT] + plus + rest


def commits_cell(commits: Mapping[str, int]) -> str:
    """``"abc1234567:234 def7654321+dirty:12"``: each commit (short) with its run count,
    most runs first (ties by name)."""
    ranked = sorted(commits.items(), key=lambda kv: (-kv[1], kv[0]))
    return " ".join(f"{short_commit(c)}:{n}" for c, n in ranked)


def provenance_markdown(
    runs: Sequence[_Run], groups: Mapping[str, Mapping[str, int]] | None = None
) -> list[str]:
    """Markdown lines: the runs by source commit, the package versions they ran with (each
    package's versions with their run counts where they differ), and the ``groups`` (name ->
    its runs by commit) whose runs come from more than one commit; ``[]`` without runs."""
    if not runs:
        return []
    groups = groups or {}
    commits = Counter(r.commit for r in runs)
    lines = [
        "## How these runs were made",
        "",
        f"Source commits (runs): {commits_cell(commits)}.",
    ]
    packages: dict[str, Counter[str]] = {}
    for r in runs:
        for name, version in r.versions.items():
            packages.setdefault(name, Counter())[str(version)] += 1
    if packages:
        parts = []
        for name in sorted(packages):
            seen = packages[name]
            missing = len(runs) - sum(seen.values())
            if len(seen) == 1 and not missing:
                parts.append(f"{name} {next(iter(seen))}")
            else:
                counts = [f"{v} ({_runs(n)})" for v, n in sorted(seen.items())]
                counts += [f"not recorded ({_runs(missing)})"] if missing else []
                parts.append(f"{name} {' / '.join(counts)}")
        lines.append(f"Packages: {', '.join(parts)}.")
    mixed = [name for name, by in groups.items() if len(by) > 1]
    if mixed:
        lines.append(
            f"**{len(mixed)} group(s) pool runs of more than one source commit**, so their "
            "numbers may mix two versions of the code (`report.csv`'s `source_commits` gives "
            "each group's): "
            + "; ".join(f"{name} ({commits_cell(groups[name])})" for name in mixed)
            + "."
        )
    lines.append("")
    return lines


__all__ = ["UNKNOWN", "commits_cell", "provenance_markdown", "short_commit"]

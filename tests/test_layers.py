"""The library's layers: the README's module table is the map, and the code keeps to it.

Every module of ``dkrc_lib`` is a row of the table "The library" in the README, listed from the
bottom up, and no module imports one listed below it (imports inside functions included: there
is no lazy-import exception)."""

import re
from pathlib import Path

from dkrc_lib import codekeys

README = Path(__file__).resolve().parents[1] / "README.md"


def _table() -> list[str]:
    text = README.read_text()
    section = text.split("### The library", 1)[1].split("\n## ", 1)[0]
    return [f"dkrc_lib.{m}" for m in re.findall(r"^\| `([\w.]+)` \|", section, flags=re.M)]


def _modules() -> list[str]:
    root = codekeys.LIBRARY
    out = []
    for path in sorted(root.rglob("*.py")):
        if path.name in ("__init__.py", "__main__.py"):
            continue
        out.append("dkrc_lib." + path.relative_to(root).with_suffix("").as_posix().replace("/", "."))
    return out


def test_every_module_is_a_row_of_the_readme_table_once():
    rows = _table()
    assert len(rows) == len(set(rows))
    assert sorted(rows) == sorted(_modules())


def test_no_module_imports_one_listed_below_it():
    rows = _table()
    rank = {m: i for i, m in enumerate(rows)}
    base = codekeys.library()

    def runs(target: str) -> set:
        """The listed modules an import of ``target`` runs (a package runs its ``__init__``'s imports)."""
        if target in rank:
            return {target}
        return {m for m in base.closure([target]) if m in rank}

    wrong = []
    for module in rows:
        ancestors = {".".join(module.split(".")[:i]) for i in range(1, module.count(".") + 1)}
        for target in base.imports(module) - ancestors:  # its own packages are running it
            for reached in runs(target) - {module}:
                if rank[reached] > rank[module]:
                    wrong.append(f"{module} imports {reached}")
    assert not wrong, "imports that run up the README's table:\n" + "\n".join(sorted(wrong))

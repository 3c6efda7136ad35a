"""Keys that follow the code a result depends on (dkrc_lib.codekeys), and what they key:
trained models, evaluations, chapters."""

import shutil

import pytest

from dkrc_lib import codekeys, registry, trained
from dkrc_lib.book import inputs


def _package(root, files: dict):
    pkg = root / "pkg"
    for name, text in {"__init__.py": "", **files}.items():
        path = pkg / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return pkg


SMALL = {
    "a.py": '"""Module a."""\nfrom . import b\n\ndef f():\n    """Doc."""\n    return b.g() + 1  # one more\n',
    "b.py": "def g():\n    from .sub import c\n    return c.h()\n",
    "sub/__init__.py": "",
    "sub/c.py": "def h():\n    return 2\n",
    "d.py": "import os\n\nX = 3\n",
}


def test_imports_are_followed_wherever_they_stand(tmp_path):
    base = codekeys.CodeBase(_package(tmp_path, SMALL))
    assert base.imports("pkg.a") == {"pkg", "pkg.b"}
    assert base.imports("pkg.b") == {"pkg", "pkg.sub", "pkg.sub.c"}  # an import inside a function counts
    assert base.closure(["pkg.a"]) == ["pkg", "pkg.a", "pkg.b", "pkg.sub", "pkg.sub.c"]
    assert base.closure(["pkg.d"]) == ["pkg", "pkg.d"]  # outside imports are not the package's
    with pytest.raises(ValueError, match="pkg has no module 'pkg.e'"):
        base.closure(["pkg.e"])


def test_a_docstring_or_comment_edit_changes_no_key_and_a_code_edit_only_its_dependents(tmp_path):
    pkg = _package(tmp_path, SMALL)
    keys = {m: codekeys.CodeBase(pkg).key([m]) for m in ("pkg.a", "pkg.b", "pkg.d")}
    a = pkg / "a.py"
    a.write_text(a.read_text().replace('"""Doc."""', '"""Another doc, longer."""').replace("# one more", "# +1"))
    (pkg / "d.py").write_text('import os\n\nX = 3\n"""What X is (an attribute docstring)."""\n')
    assert {m: codekeys.CodeBase(pkg).key([m]) for m in keys} == keys
    c = pkg / "sub" / "c.py"
    c.write_text(c.read_text().replace("return 2", "return 3"))
    after = {m: codekeys.CodeBase(pkg).key([m]) for m in keys}
    assert after["pkg.a"] != keys["pkg.a"] and after["pkg.b"] != keys["pkg.b"]  # both import c
    assert after["pkg.d"] == keys["pkg.d"]


@pytest.fixture
def library_copy(tmp_path):
    """A copy of this library to edit: the keys of trained models, evaluations and chapters
    computed from it (the real one is not touched)."""
    copy = tmp_path / "dkrc_lib"
    shutil.copytree(codekeys.LIBRARY, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def _training_keys(base) -> dict:
    return {name: base.key(spec.module_names()) for name, spec in trained.MODELS.items()}


def _evaluation_keys(base) -> dict:
    return {name: base.key([*registry.code_modules(name), "dkrc_lib.evaluate.rollouts"]) for name in registry.names()}


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_a_docstring_edit_anywhere_retrains_and_reruns_nothing(library_copy):
    before = codekeys.CodeBase(library_copy)
    modules = [f"dkrc_lib.{p.relative_to(library_copy).with_suffix('').as_posix().replace('/', '.')}"
               for p in library_copy.rglob("*.py") if p.name != "__init__.py"]
    train, games, everything = _training_keys(before), _evaluation_keys(before), before.key(modules)
    for path in sorted(library_copy.rglob("*.py")):
        text = path.read_text()
        if '"""' in text:
            i = text.index('"""') + 3
            path.write_text(text[:i] + "Edited. " + text[i:])  # the first docstring of every module
        path.write_text(path.read_text() + "\n# a comment\n")
    after = codekeys.CodeBase(library_copy)
    assert _training_keys(after) == train and _evaluation_keys(after) == games
    assert after.key(modules) == everything  # every chapter's key too, whatever modules it imported


def test_an_mpc_edit_retrains_nothing_and_changes_only_the_games_of_what_plans_with_it(library_copy):
    before = codekeys.CodeBase(library_copy)
    train, games = _training_keys(before), _evaluation_keys(before)
    # a chapter is keyed by the modules its kernel imported: one that never imported the MPC keeps its key
    ddpg_chapter = before.closure(["dkrc_lib.learn.ddpg", "dkrc_lib.evaluate.strategies", "dkrc_lib.book.ledger"])
    assert "dkrc_lib.control.mpc" not in ddpg_chapter
    chapter_key, policies_key = before.key(ddpg_chapter), before.key(["dkrc_lib.control.policies"])
    _edit(library_copy / "control" / "mpc.py", "import numpy as np\n", "import numpy as np\n\n_EDITED = 1\n")
    after = codekeys.CodeBase(library_copy)
    assert _training_keys(after) == train
    changed = {n for n, k in _evaluation_keys(after).items() if k != games[n]}
    assert {"dkrc-mpc", "dkrc-faithful-mpc", "dkrc-local-mpc", "el-mpc", "lander-dkrc-mpc"} <= changed
    assert {"ddpg", "sb3-ddpg", "lander-ddpg", "lander-sb3", "optimal"}.isdisjoint(changed)
    assert after.key(ddpg_chapter) == chapter_key
    assert after.key(["dkrc_lib.control.policies"]) != policies_key


def test_a_bilinear_trainer_edit_retrains_only_the_bilinear_models(library_copy):
    before = codekeys.CodeBase(library_copy)
    train = _training_keys(before)
    _edit(library_copy / "learn" / "bilinear.py", "import numpy as np\n", "import numpy as np\n\n_EDITED = 1\n")
    changed = {n for n, k in _training_keys(codekeys.CodeBase(library_copy)).items() if k != train[n]}
    assert changed == {"bilinear", "linear", "lander-bilinear", "lander-linear"}


def test_a_chapter_fingerprint_follows_its_modules_and_reads(tmp_path):
    source = tmp_path / "chapter.md"
    source.write_text("# a chapter\n")
    modules = ["dkrc_lib.control.mpc", "dkrc_lib.envs"]
    first = inputs.fingerprint(source, {"profile": "quick"}, [], modules)
    assert first == inputs.fingerprint(source, {"profile": "quick"}, [], list(reversed(modules)))
    assert first["code"] == codekeys.library().key(modules)
    assert inputs.fingerprint(source, {"profile": "quick"}, [], ["dkrc_lib.no_such_module"])["code"] is None
    assert inputs.fingerprint(source, {"profile": "paper"}, [], modules) != first

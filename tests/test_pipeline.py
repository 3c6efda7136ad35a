"""The book's pipeline: chapters and their parameters (dkrc_lib.book.layout), papermill runs
(dkrc_lib.book.execute) and the strict build (dkrc_lib.book.build)."""

import json
import re
import shutil
import textwrap

import pytest

from dkrc_lib import profiles
from dkrc_lib.book import build, execute, layout


def test_profiles_are_defined_once_and_refuse_unknown_names():
    assert profiles.get_profile("quick").name == "quick"
    assert profiles.get_profile("paper").dkrc_epochs == 70
    assert profiles.profile_names() == ["quick", "paper", "paper-alt-seeds", "paper-wide"]
    P = profiles.get_profile("quick")
    assert profiles.get_profile(P) is P
    with pytest.raises(ValueError, match="unknown profile 'fast'; choose one of quick, paper"):
        profiles.get_profile("fast")
    with pytest.raises(ValueError, match="unknown profile"):
        profiles.get_profile(["quick"])


def test_resolve_chapters_accepts_short_names_and_refuses_unknown():
    stems = layout.chapters()
    assert stems[0] == "01_euler_lagrange" and stems[-1] == "99_report" and stems == sorted(stems)
    assert layout.resolve_chapters(["report", "euler_lagrange"]) == ["01_euler_lagrange", "99_report"]
    assert layout.resolve_chapters([]) == stems
    with pytest.raises(ValueError, match="unknown chapter 'nope'; choose from 01_euler_lagrange"):
        layout.resolve_chapters(["nope"])


def test_toc_lists_exactly_the_chapters():
    import yaml

    toc = yaml.safe_load((layout.BOOK_DIR / "_toc.yml").read_text())
    files = [c["file"] for c in toc["chapters"]]
    assert files == [f"chapters/{c}" for c in layout.chapters()]


# -- the chapters' parameters -------------------------------------------------------------------------

@pytest.mark.parametrize("stem", layout.chapters())
def test_every_chapter_declares_valid_parameters(stem):
    params = layout.chapter_parameters(stem)
    assert list(params)[:2] == ["profile", "seed"]
    assert params["seed"].kind == "int in [0, 4294967295]"
    for p in params.values():
        assert p.help, f"{stem}: parameter {p.name} has no comment saying what it is"
    # the defaults are of their kinds, and the quick profile is accepted
    assert layout.plan_parameters([stem], "quick")[stem] == {"profile": "quick", "seed": 0}


def test_an_unknown_parameter_is_refused_naming_the_chapters_parameters():
    with pytest.raises(ValueError, match="chapter 01_euler_lagrange declares no parameter 'bogus'; its parameters "
                                         "are profile, seed, n_checks"):
        layout.plan_parameters(["01_euler_lagrange"], "quick", extra={"bogus": 1})
    with pytest.raises(ValueError, match="chapter 99_report declares no parameter 'bogus'; its parameters are "
                                         "profile, seed"):
        layout.plan_parameters(["99_report"], "quick", extra={"bogus": 1})
    stems = layout.chapters()
    with pytest.raises(ValueError, match=r"no chapter of 01_euler_lagrange, .* declares a parameter 'bogus'; their "
                                         r"parameters are profile, seed, n_checks, horizons"):
        layout.plan_parameters(stems, "quick", extra={"bogus": 1})


@pytest.mark.parametrize("value, match", [
    ("abc", r"parameter n_checks must be an integer in \[1, inf\), got 'abc'"),
    (0, r"parameter n_checks must be an integer in \[1, inf\), got 0"),
    (2.5, "parameter n_checks must be an integer"),
])
def test_a_wrong_value_is_refused_naming_the_parameter(value, match):
    with pytest.raises(ValueError, match=match):
        layout.plan_parameters(["01_euler_lagrange"], "quick", extra={"n_checks": value})


def test_a_parameter_goes_to_the_chapters_that_declare_it():
    stems = layout.resolve_chapters(["euler_lagrange", "dkrc_model", "lifted_mpc"])
    plan = layout.plan_parameters(stems, "quick", seed=2, extra={"horizons": [1, 3]})
    assert plan["01_euler_lagrange"] == {"profile": "quick", "seed": 2}
    assert plan["02_dkrc_model"]["horizons"] == plan["04_lifted_mpc"]["horizons"] == [1, 3]
    assert layout.plan_parameters(["01_euler_lagrange"], "quick", extra={"n_checks": 5})["01_euler_lagrange"][
        "n_checks"] == 5


@pytest.mark.parametrize("name", ["profile", "seed"])
def test_profile_and_seed_are_reserved(name):
    with pytest.raises(ValueError, match=f"set {name} with --{name}, not -p"):
        layout.plan_parameters(["01_euler_lagrange"], "quick", extra={name: "quick"})


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_bad_seed_is_refused(seed):
    with pytest.raises(ValueError, match=r"parameter seed must be an integer in \[0, 4294967295\]"):
        layout.plan_parameters(["01_euler_lagrange"], "quick", seed=seed)


def test_unknown_profile_is_refused():
    with pytest.raises(ValueError, match="unknown profile 'fast'"):
        layout.plan_parameters(["01_euler_lagrange"], "fast")


# -- running chapters, on a notebooks folder of our own ------------------------------------------------

HEADER = """\
---
jupytext:
  text_representation:
    extension: .md
    format_name: myst
    format_version: 0.13
kernelspec:
  display_name: Python 3
  language: python
  name: python3
---
"""


def _chapter(body: str) -> str:
    return HEADER + textwrap.dedent(body)


TINY = _chapter('''
    # A tiny chapter

    ```{code-cell} ipython3
    :tags: [parameters]

    profile = "paper"  # run profile
    seed = 0  # seed
    fail = False  # raise in the next cell
    ```

    ```{code-cell} ipython3
    if fail:
        raise RuntimeError("the chapter broke")
    print("ran with", profile, seed)
    ```
    ''')


@pytest.fixture
def notebooks(tmp_path, monkeypatch):
    folder = tmp_path / "notebooks"
    folder.mkdir()
    monkeypatch.setattr(layout, "NOTEBOOK_DIR", folder)
    return folder


def test_chapter_parameters_needs_one_parameters_cell_with_profile_and_seed(notebooks):
    (notebooks / "01_none.md").write_text(_chapter("# no parameters\n"))
    (notebooks / "02_noseed.md").write_text(_chapter('''
        ```{code-cell} ipython3
        :tags: [parameters]

        profile = "paper"  # run profile
        ```
        '''))
    (notebooks / "03_bad.md").write_text(_chapter('''
        ```{code-cell} ipython3
        :tags: [parameters]

        profile = "paper"
        seed = 0
        n: "int in [1, inf)" = -1
        ```
        '''))
    with pytest.raises(ValueError, match="chapter 01_none must have exactly one cell tagged 'parameters', has 0"):
        layout.chapter_parameters("01_none")
    with pytest.raises(ValueError, match="chapter 02_noseed declares no 'seed' parameter"):
        layout.chapter_parameters("noseed")
    with pytest.raises(ValueError, match=r"chapter 03_bad: parameter n must be an integer in \[1, inf\), got -1"):
        layout.chapter_parameters("bad")


def test_a_failed_chapter_is_never_published(notebooks, tmp_path):
    (notebooks / "01_tiny.md").write_text(TINY)
    book = tmp_path / "book"
    # a good run publishes the page, with papermill's injected cell hidden
    out = execute.run_chapter("01_tiny", {"profile": "quick", "seed": 3}, book)
    assert out == book / "chapters" / "01_tiny.ipynb" and out.exists()
    cells = json.loads(out.read_text())["cells"]
    injected = [c for c in cells if "injected-parameters" in c["metadata"].get("tags", [])]
    assert len(injected) == 1 and "remove-cell" in injected[0]["metadata"]["tags"]
    assert 'profile = "quick"' in "".join(injected[0]["source"])
    outputs = "".join(o.get("text", "") if isinstance(o.get("text"), str) else "".join(o.get("text", []))
                      for c in cells for o in c.get("outputs", []))
    assert "ran with quick 3" in outputs
    # a failing run removes it and keeps the partial notebook apart
    with pytest.raises(execute.ChapterFailed, match=r"(?s)chapter 01_tiny failed in cell \d+ .*RuntimeError: the "
                                                     r"chapter broke.*_failed/01_tiny\.ipynb"):
        execute.run_chapter("01_tiny", {"profile": "quick", "seed": 0, "fail": True}, book)
    assert (book / "_failed" / "01_tiny.ipynb").exists()
    assert not (book / "chapters" / "01_tiny.ipynb").exists()
    with pytest.raises(FileNotFoundError, match=r"chapters not executed yet: 01_tiny; the last run of 01_tiny failed"):
        build.build_book(book)
    # an unknown parameter is refused before any kernel starts
    with pytest.raises(ValueError, match="chapter 01_tiny has no parameter 'boom'; its parameters are profile, seed, fail"):
        execute.run_chapter("01_tiny", {"boom": 1}, book)
    with pytest.raises(ValueError, match="parameter fail must be True or False, got 'yes'"):
        execute.run_chapter("01_tiny", {"fail": "yes"}, book)


RENDERING = TINY.replace('print("ran with", profile, seed)', "import pygame; pygame.init(); "
                         "print('video', pygame.display.get_driver())\n"
                         "import sys, nbformat; from dkrc_lib.book import kernel; "
                         "print('skipped', [n for n in kernel.UNUSED if sys.modules.get(n, 0) is None])")


def test_a_chapters_kernel_prints_no_transport_warning_renders_off_screen_and_skips_unused_imports(
        notebooks, tmp_path, capfd, monkeypatch):
    """The kernel's stderr is the build log's: no "Kernel is running over TCP without encryption"
    (the kernel talks over IPC sockets), no SDL probe for a display or a sound card. It is the
    book's kernel: nbformat's jsonschema builds no IRI parser there."""
    for name in execute.KERNEL_ENV:
        monkeypatch.delenv(name, raising=False)
    (notebooks / "01_tiny.md").write_text(RENDERING)
    out = execute.run_chapter("01_tiny", {"profile": "quick", "seed": 0}, tmp_path / "book")
    assert "video offscreen" in out.read_text()
    assert "skipped ['rfc3987_syntax']" in out.read_text()
    err = capfd.readouterr().err
    for noise in ("WARNING", "without encryption", "XDG_RUNTIME_DIR", "ALSA"):
        assert noise not in err, err[-2000:]


SLOW = TINY.replace('print("ran with", profile, seed)', "import time; time.sleep(1.5)")


def test_a_run_not_on_a_terminal_logs_a_line_per_chapter_start_and_end_and_sparse_progress(
        notebooks, tmp_path, capfd, monkeypatch):
    (notebooks / "01_tiny.md").write_text(SLOW)
    monkeypatch.setenv(execute.PROGRESS_ENV, "0.3")
    lines = []
    execute.run_chapters(["01_tiny"], "quick", tmp_path / "book", echo=lambda text, **_: lines.append(text))
    assert lines[0] == "[1/1] 01_tiny (profile quick): no earlier run in this book: it trains and plays what it " \
                       "needs ..."
    assert re.fullmatch(r"\[1/1\] 01_tiny done in [\d.]+ s: 0 models trained, 0 reused; 0 evaluations played, "
                        r"0 reused", lines[1]), lines[1]
    progress = re.findall(r"  01_tiny: (\d+)/(\d+) cells done, 00:0\d in the chapter\n", capfd.readouterr().err)
    assert progress and all(int(done) <= int(total) for done, total in progress)  # the bar's own redraws: none
    execute.run_chapters(["01_tiny"], "quick", tmp_path / "book", echo=lambda text, **_: lines.append(text),
                          force=True)
    assert "its last run read 0 trained models (0 here to reuse) and 0 evaluations (0 here)" in lines[3]
    for bad in ("0", "soon", "inf"):
        monkeypatch.setenv(execute.PROGRESS_ENV, bad)
        with pytest.raises(ValueError, match="DKRC_PROGRESS_SECONDS must be a number of seconds above 0"):
            execute.run_chapters(["01_tiny"], "quick", tmp_path / "book", force=True,
                                  echo=lambda *a, **k: pytest.fail("a chapter started"))


TIMED = TINY.replace('print("ran with", profile, seed)',
                     "import os, time; t0 = time.time(); time.sleep(1.0); "
                     "print(os.environ['DKRC_CHAPTER_PARAMETERS'], t0, time.time())")


def _ran(book, stem) -> tuple[str, float, float]:
    """What a TIMED chapter printed: the chapter its kernel was told it runs, when its cell began and ended."""
    (cell,) = [c for c in json.loads((book / "chapters" / f"{stem}.ipynb").read_text())["cells"]
               if c["cell_type"] == "code" and "time.sleep" in "".join(c["source"])]
    told, start, end = "".join(cell["outputs"][0]["text"]).split()
    return told.split(":")[0], float(start), float(end)


def test_chapters_side_by_side_wait_for_those_they_build_on_and_a_failure_starts_no_other(
        notebooks, tmp_path, monkeypatch, data_dir):
    """``jobs=2``: a chapter that builds on none runs beside the first; one that builds on the first
    starts after it ends; each kernel is told its own chapter. When the first fails, the chapter
    beside it runs to its end, the one that builds on it never starts, and the failure is raised."""
    for stem in ("01_first", "02_beside", "03_after_first"):
        (notebooks / f"{stem}.md").write_text(TIMED)
    monkeypatch.setattr(execute, "BUILDS_ON", {"03_after_first": ("01_first",)})
    book, lines = tmp_path / "book", []
    execute.run_chapters(None, "quick", book, echo=lambda text, **_: lines.append(text), jobs=2)
    ran = {stem: _ran(book, stem) for stem in ("01_first", "02_beside", "03_after_first")}
    assert all(told == stem for stem, (told, _, _) in ran.items()), ran
    assert ran["02_beside"][1] < ran["01_first"][2] and ran["01_first"][1] < ran["02_beside"][2]  # side by side
    assert ran["03_after_first"][1] > ran["01_first"][2]
    assert "[2] 02_beside (profile quick) starts beside 01_first" in lines, lines
    assert None not in execute.read_timings("quick", list(ran)).values()

    (notebooks / "01_first.md").write_text(TIMED.replace("fail = False", "fail = True"))
    shutil.rmtree(book)
    with pytest.raises(execute.ChapterFailed, match="01_first"):
        execute.run_chapters(None, "quick", book, echo=lambda *a, **k: None, jobs=2, force=True)
    assert not (book / "chapters" / "01_first.ipynb").exists()
    assert not (book / "chapters" / "03_after_first.ipynb").exists()
    assert (book / "chapters" / "02_beside.ipynb").exists()  # it had started: it ran to its end


DYING = TINY.replace('raise RuntimeError("the chapter broke")', "import os; os._exit(1)")


def test_a_chapter_whose_kernel_died_is_not_published(notebooks, tmp_path):
    (notebooks / "01_tiny.md").write_text(DYING)
    book = tmp_path / "book"
    execute.run_chapter("01_tiny", {"profile": "quick", "seed": 0}, book)
    assert (book / "chapters" / "01_tiny.ipynb").exists()
    try:
        execute.run_chapter("01_tiny", {"profile": "quick", "seed": 0, "fail": True}, book)
    except execute.ChapterFailed:
        pass
    except Exception as err:  # the exception it raises today
        assert False, f"{type(err).__name__}: {err}"
    assert not (book / "chapters" / "01_tiny.ipynb").exists()
    assert (book / "_failed" / "01_tiny.ipynb").exists()


def test_build_refuses_missing_chapters(notebooks, tmp_path):
    (notebooks / "01_tiny.md").write_text(TINY)
    with pytest.raises(FileNotFoundError, match=r"chapters not executed yet: 01_tiny \(run `python -m dkrc_lib run`"):
        build.build_book(tmp_path / "book")


def test_a_failing_strict_build_reports_its_warnings(notebooks, tmp_path):
    book = tmp_path / "book"
    book.mkdir()
    (book / "_config.yml").write_text('title: "t"\nonly_build_toc_files: true\nexecute:\n  execute_notebooks: "off"\n')
    (book / "_toc.yml").write_text("format: jb-book\nroot: intro\n")
    (book / "intro.md").write_text("# Intro\n\nSee {ref}`no-such-label`.\n")
    with pytest.raises(build.BuildFailed, match="the book did not build") as info:
        build.build_book(book, strict=True)
    message = str(info.value)
    assert message.startswith("the book did not build (1 warnings or errors):")
    assert "intro.md:3: WARNING: undefined label: 'no-such-label'" in message
    assert "Traceback" not in message


def test_prepare_book_dir_copies_the_static_sources_only(tmp_path):
    dest = layout.prepare_book_dir(tmp_path / "book")
    assert (dest / "_config.yml").read_text() == (layout.BOOK_DIR / "_config.yml").read_text()
    assert (dest / "_toc.yml").exists() and (dest / "intro.md").exists()
    assert not (dest / "chapters").exists() and not (dest / "_build").exists()
    assert layout.prepare_book_dir(layout.BOOK_DIR) == layout.BOOK_DIR  # the book itself is left alone


READER = _chapter('''
    # A chapter that reads a file

    ```{code-cell} ipython3
    :tags: [parameters]

    profile = "paper"  # run profile
    seed = 0  # seed
    path = ""  # a file the chapter reads
    ```

    ```{code-cell} ipython3
    from dkrc_lib.reads import record_read

    record_read(path)
    print(open(path).read())
    ```
    ''')


def test_a_chapter_runs_again_only_when_an_input_changed(notebooks, tmp_path, data_dir):
    (notebooks / "01_reader.md").write_text(READER)
    book, data = tmp_path / "book", tmp_path / "input.txt"
    data.write_text("first")
    lines = []

    def run(seed=0, **options):
        lines.clear()
        return execute.run_chapters(["reader"], "quick", book, seed=seed, extra={"path": str(data)},
                                     echo=lambda line, **_: lines.append(line), **options)

    assert list(run()) == ["01_reader"]  # a first run executes
    assert run() == {} and "inputs unchanged since its last run, not executed again" in lines[0]
    data.write_text("second")  # a file it read changed
    assert list(run()) == ["01_reader"]
    assert list(run(seed=1)) == ["01_reader"]  # a parameter changed
    assert run(seed=1) == {}
    (notebooks / "01_reader.md").write_text(READER.replace("# A chapter", "# The chapter"))  # its source
    assert list(run(seed=1)) == ["01_reader"]
    assert list(run(seed=1, force=True)) == ["01_reader"]
    # the code it ran: the library modules its kernel imported, keyed by their syntax trees
    stamp = json.loads((book / "_stamps" / "01_reader.json").read_text())["inputs"]
    assert "dkrc_lib.reads" in stamp["modules"] and "dkrc_lib.control.mpc" not in stamp["modules"]
    assert "record-modules" not in (book / "chapters" / "01_reader.ipynb").read_text()  # not published
    from dkrc_lib import codekeys

    real_key = codekeys.CodeBase.key
    with pytest.MonkeyPatch.context() as mp:  # an edit of a module it did not import: not run again
        mp.setattr(codekeys.CodeBase, "key", lambda self, ms: real_key(self, [m for m in ms if "mpc" not in m]))
        assert run(seed=1) == {}
    with pytest.MonkeyPatch.context() as mp:  # an edit of code it ran: run again
        mp.setattr(codekeys.CodeBase, "key", lambda self, ms: "edited" if "dkrc_lib.reads" in ms else real_key(self, ms))
        assert list(run(seed=1)) == ["01_reader"]
    assert list(run(seed=1)) == ["01_reader"]  # and back
    (book / "chapters" / "01_reader.ipynb").unlink()  # its page is gone
    assert list(run(seed=1)) == ["01_reader"]
    assert any(line.startswith("time per chapter: 01_reader") for line in lines)
    assert execute.read_timings("quick", ["01_reader", "02_never"])["01_reader"] > 0
    assert execute.read_timings("quick", ["02_never"]) == {"02_never": None}


def test_reads_inside_a_sweep_task_folder_are_not_a_chapters_inputs(tmp_path, monkeypatch):
    from dkrc_lib import paths, reads

    log = tmp_path / "reads.txt"
    monkeypatch.setenv(reads.READS_ENV, str(log))
    reads.record_read(tmp_path / "kept.json")
    with paths.data_root(tmp_path / "task"):
        reads.record_read(tmp_path / "task" / "artifact.json")
    assert reads.reads_of(log) == [str((tmp_path / "kept.json").resolve())]


def test_the_read_log_lists_the_modules_a_chapter_imported_apart_from_its_files(tmp_path, monkeypatch):
    import sys

    from dkrc_lib import reads

    log = tmp_path / "reads.txt"
    monkeypatch.setenv(reads.READS_ENV, str(log))
    reads.record_read(tmp_path / "kept.json")
    reads.record_modules()
    modules = reads.modules_of(log)
    assert "dkrc_lib.reads" in modules and all(m in sys.modules for m in modules)
    assert all(m == "dkrc_lib" or m.startswith("dkrc_lib.") for m in modules)
    assert reads.reads_of(log) == [str((tmp_path / "kept.json").resolve())]


def test_a_bad_engine_or_an_address_without_ray_is_refused_before_any_chapter(tmp_path):
    with pytest.raises(ValueError, match="unknown engine 'cluster'"):
        execute.run_chapters(["01_euler_lagrange"], "quick", tmp_path / "book", engine="cluster")
    with pytest.raises(ValueError, match="--address needs --engine ray"):
        execute.run_chapters(["01_euler_lagrange"], "quick", tmp_path / "book", engine="pool",
                              address="127.0.0.1:1")
    assert not (tmp_path / "book").exists()

"""The book's pipeline: MyST notebooks -> papermill-executed notebooks -> Jupyter Book.

Each chapter is a jupytext (MyST markdown) notebook in ``notebooks/`` with a cell
tagged ``parameters`` (:mod:`.parameters` reads and checks it). :func:`run_chapters`
checks every chapter name and parameter first, then converts each chapter with
jupytext and executes it with papermill; only a chapter that ran to the end is
published as ``<book>/chapters/<stem>.ipynb`` (with the injected cell hidden), with
the fingerprint of its inputs (:mod:`.inputs`) in ``<book>/_stamps/<stem>.json``; a
later :func:`run_chapters` skips a chapter whose inputs are unchanged; the stamp also
says how the page was made (profile, seed, wall time, library version, git commit,
date), which :func:`write_status_page` turns into the book's execution-status page
before each build. While a chapter runs, papermill's bar shows which cell runs and
for how long. A chapter that
fails is kept as ``<book>/_failed/<stem>.ipynb`` and its page is removed, so
:func:`build_book` refuses to build until it has run. The build is a
strict Jupyter Book build whose warnings are reported as :class:`BuildFailed`.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..artifacts import ArtifactError, atomic_write_bytes, read_json, write_json
from ..config import check_choice, check_int
from ..reads import READS_ENV, modules_of, reads_of
from . import kernel
from .inputs import fingerprint
from .parameters import Parameter, check_parameters, read_parameters
from ..paths import REPO_ROOT, artifacts_dir, results_dir
from ..profiles import get_profile

__all__ = [
    "NOTEBOOK_DIR",
    "BOOK_DIR",
    "ChapterFailed",
    "BuildFailed",
    "chapters",
    "resolve_chapters",
    "chapter_parameters",
    "plan_parameters",
    "prepare_book_dir",
    "run_chapter",
    "is_up_to_date",
    "run_chapters",
    "read_timings",
    "run_record",
    "write_status_page",
    "build_book",
]

NOTEBOOK_DIR = REPO_ROOT / "notebooks"
BOOK_DIR = REPO_ROOT / "book"
BOOK_DIR_ENV = "DKRC_BOOK_DIR"
"""Environment variable naming the book folder a chapter's kernel runs for (set by
:func:`run_chapter`; unset, :data:`BOOK_DIR`): its tables' CSV files go there."""
PARAMETERS_ENV = "DKRC_CHAPTER_PARAMETERS"
"""Environment variable with the chapter a kernel runs and the names of its parameters
(``"03_dkrc_control:profile,seed"``), set by :func:`run_chapter`: the kernel's line "This page ran
with ..." (:func:`dkrc_lib.book.pages.ran_with`) takes them from it instead of reading the chapter
with jupytext, whose import (nbformat's jsonschema) costs seconds. Unset (a chapter opened in
JupyterLab), the kernel reads the chapter."""
DOWNLOADS = Path("_static") / "downloads"
"""Where in the book folder the tables' CSV files go (:func:`dkrc_lib.book.pages.download`;
Sphinx copies ``_static`` beside the pages)."""
_GENERATED = {"_build", "chapters", "_failed", "_stamps", "status.md"}
_BUILDING = ".building"
"""Marker in ``<book>/_build`` while a build runs: found at the start of the next build, it means
the last one was killed, and the next builds from scratch (Sphinx would load its half-written state)."""
STATUS_PAGE = "status.md"
"""The execution-status page, generated in the book folder by :func:`build_book` (never committed)."""


KERNEL_ENV = {"SDL_VIDEODRIVER": "offscreen", "SDL_AUDIODRIVER": "dummy"}
"""What the chapters' kernels get unless the environment names its own: pygame (Gymnasium's
renderer of the animations' frames) draws off screen and opens no sound device, so SDL neither
probes for a display ("XDG_RUNTIME_DIR is invalid or not set") nor for ALSA's sound cards."""


PROGRESS_ENV = "DKRC_PROGRESS_SECONDS"
"""Seconds between the progress lines of a run whose output is not a terminal (a log file, CI):
default 60. On a terminal the bar redraws in place every few seconds instead."""


def progress_seconds() -> float:
    """The interval of :data:`PROGRESS_ENV`.

    Raises
    ------
    ValueError
        If it is set to anything but a number of seconds above 0.
    """
    raw = os.environ.get(PROGRESS_ENV, "60")
    try:
        every = float(raw)
    except ValueError:
        every = -1.0
    if not 0 < every < float("inf"):
        raise ValueError(f"{PROGRESS_ENV} must be a number of seconds above 0, got {raw!r}")
    return every


def _kernel_manager(socket_dir: str, env: dict[str, str]):
    """The kernel manager class of a chapter's run: its kernel talks to papermill over Unix sockets
    in ``socket_dir`` (ZeroMQ's IPC transport), not over TCP on localhost, for which ipykernel warns
    that the connection is unencrypted (the warning's own remedy), and starts with this process's
    environment plus ``env`` (the chapter's own variables: two chapters may run side by side), as
    :mod:`.kernel` (ipykernel's launcher without the imports a chapter never uses)."""
    from jupyter_client.manager import AsyncKernelManager
    from traitlets import default

    class IPCKernelManager(AsyncKernelManager):
        @default("transport")
        def _transport_default(self):
            return "ipc"

        @default("ip")
        def _ip_default(self):  # the sockets' path prefix under IPC
            return str(Path(socket_dir) / "kernel")

        async def _async_pre_start_kernel(self, **kw):
            kw["env"] = {**KERNEL_ENV, **kw.get("env", os.environ), **env}
            cmd, kw = await super()._async_pre_start_kernel(**kw)
            return [kernel.MODULE if part == "ipykernel_launcher" else part for part in cmd], kw

    return IPCKernelManager


class ChapterFailed(RuntimeError):
    """A chapter raised while papermill executed it."""


class BuildFailed(RuntimeError):
    """The strict Jupyter Book build reported warnings or errors."""


def chapters() -> list[str]:
    """The chapters, by file stem, in book order (their file names sort in that order)."""
    return sorted(p.stem for p in NOTEBOOK_DIR.glob("*.md"))


def resolve_chapters(names: list[str] | None) -> list[str]:
    """Map chapter names (stems, or stems without their number) to stems, in book order.

    Raises
    ------
    ValueError
        If a name is not a chapter.
    """
    known = chapters()
    if not names:
        return known
    short = {re.sub(r"^\d+_", "", stem): stem for stem in known}
    picked = []
    for name in names:
        stem = name if name in known else short.get(name)
        if stem is None:
            raise ValueError(
                f"unknown chapter {name!r}; choose from {', '.join(known)}"
            )
        picked.append(stem)
    return [s for s in known if s in picked]


def chapter_parameters(stem: str) -> dict[str, Parameter]:
    """The parameters a chapter declares in its cell tagged ``parameters``.

    Raises
    ------
    ValueError
        If the chapter has no such cell, or the cell does not declare ``profile`` and ``seed``.
    """
    import jupytext

    (stem,) = resolve_chapters([stem])
    notebook = jupytext.read(NOTEBOOK_DIR / f"{stem}.md")
    cells = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    if len(cells) != 1:
        raise ValueError(f"chapter {stem} must have exactly one cell tagged 'parameters', has {len(cells)}")
    try:
        params = read_parameters(cells[0].source)
    except ValueError as err:
        raise ValueError(f"chapter {stem}: {err}") from None
    for required in ("profile", "seed"):
        if required not in params:
            raise ValueError(f"chapter {stem} declares no '{required}' parameter")
    return params


def plan_parameters(stems: list[str], profile: str, seed: int = 0, extra: dict | None = None) -> dict[str, dict]:
    """The checked parameters of each chapter: ``{stem: {name: value}}``.

    ``profile`` and ``seed`` go to every chapter; each ``extra`` parameter goes to the
    chapters that declare it and must be declared by at least one of ``stems``.

    Raises
    ------
    ValueError
        For an unknown profile, a bad seed, an extra parameter no chapter declares
        (naming the chapters' parameters), or a value of the wrong kind.
    """
    extra = dict(extra or {})
    for reserved in ("profile", "seed"):
        if reserved in extra:
            raise ValueError(f"set {reserved} with --{reserved}, not -p")
    declared = {stem: chapter_parameters(stem) for stem in stems}
    for name in extra:
        if not any(name in params for params in declared.values()):
            if len(stems) == 1:
                raise ValueError(f"chapter {stems[0]} declares no parameter {name!r}; its parameters are "
                                 f"{', '.join(declared[stems[0]])}")
            raise ValueError(f"no chapter of {', '.join(stems)} declares a parameter {name!r}; their parameters "
                             f"are {', '.join(dict.fromkeys(n for params in declared.values() for n in params))}")
    plan = {}
    for stem, params in declared.items():
        values = {"profile": profile, "seed": seed, **{k: v for k, v in extra.items() if k in params}}
        plan[stem] = check_parameters(stem, params, values)
    return plan


def prepare_book_dir(dest: str | os.PathLike) -> Path:
    """Copy the book's static sources (config, toc, pages) into ``dest`` for a build elsewhere."""
    dest = Path(dest)
    if dest.resolve() == BOOK_DIR.resolve():
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    for item in BOOK_DIR.iterdir():
        if item.name in _GENERATED:
            continue
        target = dest / item.name
        if item.is_dir():  # not another build's tables
            shutil.copytree(item, target, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns(DOWNLOADS.name) if item.name == "_static" else None)
        else:
            shutil.copy2(item, target)
    return dest


_RECORD_MODULES_TAG = "record-modules"
"""Tag of the cell the pipeline appends to a chapter to note the modules its kernel imported
(:func:`dkrc_lib.reads.record_modules`); it is removed from the published notebook."""


def _with_module_record(notebook):
    import nbformat

    cell = nbformat.v4.new_code_cell("from dkrc_lib import reads\nreads.record_modules()")
    cell.metadata["tags"] = [_RECORD_MODULES_TAG]
    notebook.cells.append(cell)
    return notebook


def _publishable(path: Path) -> None:
    """Hide the injected parameters cell and drop the module-recording cell."""
    nb = json.loads(path.read_text())
    nb["cells"] = [c for c in nb["cells"] if _RECORD_MODULES_TAG not in c.get("metadata", {}).get("tags", [])]
    for cell in nb["cells"]:
        tags = cell.get("metadata", {}).get("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            tags.append("remove-cell")
            cell["metadata"]["tags"] = tags
    path.write_text(json.dumps(nb, indent=1) + "\n")


class _KnownParameters(logging.Filter):
    """Drop papermill's "Passed unknown parameter" warning: its own parser does not read the kinds
    of :mod:`.parameters` (``n: "int in [1, inf)" = 3``), and every name was checked already."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Passed unknown parameter")


logging.getLogger("papermill").addFilter(_KnownParameters())


def run_chapter(stem: str, parameters: dict, book_dir: str | os.PathLike = BOOK_DIR,
                progress: bool = True) -> Path:
    """Execute one chapter with papermill; returns the executed notebook.

    ``parameters`` are checked against the chapter's declared ones first. The
    notebook is executed into a temporary file and published under
    ``<book>/chapters/`` only when every cell ran. With ``progress``, a bar on a terminal
    (elsewhere a line every :func:`progress_seconds`) says which cell runs; without, the caller
    reports progress (:func:`run_chapters` does, for chapters run side by side).

    Raises
    ------
    ValueError
        For a parameter the chapter does not declare or a value of the wrong kind.
    ChapterFailed
        Naming the notebook, the cell and the error, if a cell raised. The partly
        executed notebook is left in ``<book>/_failed/`` and the chapter's page is removed.
    """
    import jupytext
    import papermill as pm
    from papermill.exceptions import PapermillExecutionError

    (stem,) = resolve_chapters([stem])
    declared = chapter_parameters(stem)
    parameters = check_parameters(stem, declared, parameters)
    book_dir = Path(book_dir)
    output = book_dir / "chapters" / f"{stem}.ipynb"
    failed = book_dir / "_failed" / f"{stem}.ipynb"
    stamp = _stamp_path(stem, book_dir)
    stamp.unlink(missing_ok=True)
    notebook = jupytext.read(NOTEBOOK_DIR / f"{stem}.md")
    start = time.perf_counter()
    on_terminal = progress and sys.stderr.isatty()
    with tempfile.TemporaryDirectory() as tmp, open(os.devnull, "w") as hidden, \
            (_Heartbeat(5.0 if on_terminal else progress_seconds(), lines=not on_terminal) if progress
             else contextlib.nullcontext()):
        source, executed = Path(tmp) / f"{stem}.ipynb", Path(tmp) / f"{stem}.executed.ipynb"
        reads_log = Path(tmp) / "reads.txt"
        jupytext.write(_with_module_record(notebook), source)
        kernel_env = {READS_ENV: str(reads_log),  # the kernel inherits it and lists the files it reads,
                      BOOK_DIR_ENV: str(book_dir.resolve()),  # writes its tables' CSV there
                      PARAMETERS_ENV: f"{stem}:{','.join(declared)}"}  # and says what it ran with
        try:
            pm.execute_notebook(
                str(source),
                str(executed),
                parameters=parameters,
                kernel_name="python3",
                kernel_manager_class=_kernel_manager(tmp, kernel_env),
                cwd=str(REPO_ROOT),
                progress_bar={"desc": stem, "leave": False, "dynamic_ncols": True} if on_terminal
                else {"desc": stem, "file": hidden},  # not a terminal: the heartbeat's lines instead
                log_output=False,
            )
        except Exception as err:  # a cell raised, or the kernel died (nbclient's DeadKernelError), ...
            failed.parent.mkdir(parents=True, exist_ok=True)
            output.unlink(missing_ok=True)
            kept = ""
            if executed.exists():
                shutil.move(executed, failed)
                kept = f"the partly executed notebook is {failed}; "
            if isinstance(err, PapermillExecutionError):
                what = (f"failed in cell {err.cell_index} (execution count {err.exec_count}): "
                        f"{err.ename}: {err.evalue}")
            else:
                what = f"did not run to the end: {type(err).__name__}: {err}"
            raise ChapterFailed(f"chapter {stem} {what}\n{kept}the chapter's page was removed") from None
        _publishable(executed)
        output.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(executed, output)
        reads, modules = reads_of(reads_log), modules_of(reads_log)
    failed.unlink(missing_ok=True)
    write_json(stamp, {"chapter": stem,
                       "inputs": fingerprint(NOTEBOOK_DIR / f"{stem}.md", parameters, reads, modules),
                       "run": run_record(parameters, time.perf_counter() - start)})
    return output


class _Heartbeat:
    """While a chapter runs: on a terminal, redraw the progress bars every ``every`` seconds, so that
    their clocks tick (tqdm redraws only when a cell ends, and one cell can take minutes); elsewhere
    (``lines``), print one line per bar every ``every`` seconds: which cell of how many, how long."""

    def __init__(self, every: float = 5.0, lines: bool = False):
        import threading

        self.every, self.lines, self._stop = every, lines, threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self):
        from tqdm import tqdm

        while not self._stop.wait(self.every):
            for bar in list(getattr(tqdm, "_instances", ())):
                try:
                    if self.lines:
                        elapsed = tqdm.format_interval(bar.format_dict["elapsed"])
                        print(f"  {bar.desc}: {bar.n}/{bar.total} cells done, {elapsed} in the chapter",
                              file=sys.stderr, flush=True)
                    else:
                        bar.refresh()
                except Exception:  # a bar closed meanwhile
                    pass

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(REPO_ROOT), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def run_record(parameters: dict, seconds: float) -> dict:
    """How a chapter ran: its profile and seed, wall time, engine, numeric paths, library version, git
    commit, date (UTC)."""
    import datetime as dt

    from .. import __version__
    from ..numerics import state

    from ..workers import engine

    commit = _git("rev-parse", "--short=10", "HEAD")
    if commit and _git("status", "--porcelain", "--untracked-files=no", "--", "dkrc_lib", "notebooks", "data/paper"):
        commit += "*"  # with local changes
    return {
        "profile": parameters.get("profile"),
        "seed": parameters.get("seed"),
        "parameters": json.loads(json.dumps(parameters, default=str)),
        "seconds": round(seconds, 1),
        "engine": engine()[0],
        "numerics": state(),
        "library_version": __version__,
        "commit": commit or "unknown",
        "finished": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
    }


def _stamp_path(stem: str, book_dir: Path) -> Path:
    return Path(book_dir) / "_stamps" / f"{stem}.json"


def is_up_to_date(stem: str, parameters: dict, book_dir: str | os.PathLike = BOOK_DIR) -> bool:
    """Whether the chapter's published page was made from the inputs it would have now.

    True when the page and its stamp exist and the fingerprint of the chapter's
    source, ``parameters``, the paper's values, the code of the modules the last run imported
    and the files it read (all hashed again now) equals the stamp's.
    """
    book_dir = Path(book_dir)
    if not (book_dir / "chapters" / f"{stem}.ipynb").exists():
        return False
    try:
        stamp = read_json(_stamp_path(stem, book_dir))
        recorded = stamp["inputs"]
        reads, modules = list(recorded["reads"]), list(recorded["modules"])
    except (ArtifactError, KeyError, TypeError):
        return False
    return fingerprint(NOTEBOOK_DIR / f"{stem}.md", parameters, reads, modules) == recorded


def _timing_path(profile: str, stem: str) -> Path:
    return results_dir(get_profile(profile).name) / "timings" / f"{stem}.json"


def read_timings(profile: str, stems: list[str]) -> dict[str, float | None]:
    """The wall time (seconds) of the last execution of each chapter of ``stems`` in this profile,
    as recorded by :func:`run_chapters` (None for a chapter never run). The report shows them."""
    from ..reads import record_read

    out = {}
    for stem in stems:
        path = _timing_path(profile, stem)
        record_read(path)
        try:
            out[stem] = float(read_json(path)["seconds"])
        except (ArtifactError, KeyError, TypeError, ValueError):
            out[stem] = None
    return out


@contextlib.contextmanager
def _engine(engine: str | None, address: str | None):
    """Within the block, the chapters' kernels inherit ``$DKRC_ENGINE`` and ``$DKRC_RAY_ADDRESS``
    (:mod:`dkrc_lib.workers`) set to ``engine`` and ``address`` (None: as they are). Everything is
    checked first, and a cluster's address is tried."""
    from .. import workers

    if engine is not None:
        check_choice("engine", engine, workers.ENGINES)
    if address is not None and (engine or workers.engine()[0]) != "ray":
        raise ValueError("--address needs --engine ray")
    wanted = {k: v for k, v in ((workers.ENGINE_ENV, engine), (workers.ADDRESS_ENV, address)) if v is not None}
    before = {k: os.environ.get(k) for k in wanted}
    os.environ.update(wanted)
    try:
        address = workers.engine()[1]  # also an engine set from outside is checked
        if address is not None:
            workers.check_reachable(address)
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_chapters(
    names: list[str] | None,
    profile: str,
    book_dir: str | os.PathLike = BOOK_DIR,
    seed: int | None = None,
    extra: dict | None = None,
    echo=print,
    force: bool = False,
    engine: str | None = None,
    address: str | None = None,
    jobs: int = 1,
) -> dict[str, float]:
    """Execute chapters in book order; returns the wall times (seconds) of those executed.

    ``seed`` is the training seed a chapter shows in detail (default: the profile's first seed).
    ``engine`` and ``address`` choose where the chapters' trainings and games run
    (:mod:`dkrc_lib.workers`; None: ``$DKRC_ENGINE``, by default the local worker pool).
    ``jobs`` chapters run side by side, each once the chapters it builds on (:data:`BUILDS_ON`)
    are done: the test suite's quick chapters, whose kernels use a core each, do; the book's own
    build runs one at a time (``jobs=1``), so that the speeds it measures have no neighbour.

    Everything is checked (profile, chapter names, parameters) before the first
    chapter runs. A chapter whose inputs are unchanged since its last successful run
    (:func:`is_up_to_date`) is not executed again, unless ``force``. Each time is also
    written to ``data/results/<profile>/timings/<chapter>.json``.
    """
    prof = get_profile(profile)
    profile = prof.name
    seed = prof.first_seed if seed is None else seed
    stems = resolve_chapters(names)
    plan = plan_parameters(stems, profile, seed, extra)
    progress_seconds()  # a bad interval is refused before any chapter runs
    jobs = check_int("jobs", jobs)
    with _engine(engine, address):
        run = _run_all if jobs == 1 else functools.partial(_run_side_by_side, jobs=jobs)
        durations = run(stems, plan, profile, prepare_book_dir(book_dir), echo, force)
    if durations:
        echo("time per chapter: " + ", ".join(f"{s} {t:.0f} s" for s, t in durations.items())
             + f"; {sum(durations.values()):.0f} s in all", flush=True)
    return durations


def _run_all(stems, plan, profile, book_dir, echo, force) -> dict[str, float]:
    """Execute the chapters ``stems`` not up to date (all with ``force``); their wall times."""
    durations = {}
    for i, stem in enumerate(stems, 1):
        if not force and is_up_to_date(stem, plan[stem], book_dir):
            echo(f"[{i}/{len(stems)}] {stem}: inputs unchanged since its last run, not executed again", flush=True)
            continue
        before = _work_files(profile)
        echo(f"[{i}/{len(stems)}] {stem} (profile {profile}): {_what_it_will_use(stem, book_dir, before)} ...",
             flush=True)
        durations[stem] = _timed_run(stem, plan[stem], profile, book_dir)
        echo(f"[{i}/{len(stems)}] {stem} done in {durations[stem]:.1f} s: "
             f"{_what_it_did(stem, book_dir, before, _work_files(profile))}", flush=True)
    return durations


BUILDS_ON = {
    "03_dkrc_control": ("02_dkrc_model",),
    "04_lifted_mpc": ("02_dkrc_model", "03_dkrc_control"),
    "06_strategies": ("02_dkrc_model", "03_dkrc_control", "05_ddpg"),
    "07_robustness": ("02_dkrc_model", "03_dkrc_control", "05_ddpg"),
    "09_sample_efficiency": ("02_dkrc_model", "03_dkrc_control", "05_ddpg"),
    "99_report": "every chapter",
}
"""The chapters whose models and games a chapter reuses (what its stamp's reads hold of theirs); a
chapter not named builds on none. Side by side (:func:`run_chapters`' ``jobs``), a chapter starts
once those are done, so that no two kernels train the same model; ``tests/test_notebooks.py``
checks that the chapters run side by side read nothing the other made meanwhile."""


def _builds_on(stem: str, stems: list[str]) -> set[str]:
    """Of ``stems``, those that ``stem`` must wait for (its :data:`BUILDS_ON`, all for the report)."""
    needs = BUILDS_ON.get(stem, ())
    return {s for s in stems if s != stem} if needs == "every chapter" else set(needs) & set(stems)


def _run_side_by_side(stems, plan, profile, book_dir, echo, force, jobs: int) -> dict[str, float]:
    """:func:`_run_all`, ``jobs`` chapters at a time in threads (each waits on its kernel), each
    started in book order once the chapters it builds on are done. One line a chapter at its start
    and end, a line per running chapter every :func:`progress_seconds`. A failure lets the running
    chapters end, starts no other and is raised."""
    import concurrent.futures as cf

    todo = [s for s in stems if force or not is_up_to_date(s, plan[s], book_dir)]
    for stem in sorted(set(stems) - set(todo), key=stems.index):
        echo(f"{stem}: inputs unchanged since its last run, not executed again", flush=True)
    durations, running, failure = {}, {}, None
    needs = {stem: _builds_on(stem, stems) for stem in todo}
    with cf.ThreadPoolExecutor(jobs) as pool, _Heartbeat(progress_seconds(), lines=True):
        while (todo and failure is None) or running:
            ready = [s for s in todo if not (needs[s] & (set(todo) | set(running.values())))]
            while failure is None and ready and len(running) < jobs:
                stem = ready.pop(0)
                todo.remove(stem)
                echo(f"[{len(durations) + len(running) + 1}] {stem} (profile {profile}) starts beside "
                     f"{', '.join(running.values()) or 'no other chapter'}", flush=True)
                running[pool.submit(_timed_run, stem, plan[stem], profile, book_dir, False)] = stem
            assert running, f"chapters waiting on each other: {todo}"
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for future in done:
                stem = running.pop(future)
                try:
                    durations[stem] = future.result()
                except BaseException as err:  # noqa: BLE001 (raised below, once the others are done)
                    failure = failure or err
                    continue
                echo(f"{stem} done in {durations[stem]:.1f} s", flush=True)
    if failure is not None:
        raise failure
    return durations


def _timed_run(stem: str, parameters: dict, profile: str, book_dir: Path, progress: bool = True) -> float:
    """:func:`run_chapter`, its wall time (seconds) returned and written to the chapter's timing file."""
    start = time.perf_counter()
    run_chapter(stem, parameters, book_dir, progress=progress)
    seconds = time.perf_counter() - start
    write_json(_timing_path(profile, stem), {"chapter": stem, "seconds": round(seconds, 1)})
    return seconds


def _work_files(profile: str) -> dict[str, set[str]]:
    """The trained models and the played evaluations of ``profile`` now in the data folder."""
    evaluations = results_dir(profile) / "evaluations"
    return {"models": {str(p.resolve()) for p in artifacts_dir(profile).glob("*.safetensors")},
            "evaluations": {str(p.resolve()) for p in evaluations.glob("*.json")}}


def _read_work(reads) -> dict[str, set[str]]:
    return {"models": {p for p in reads if p.endswith(".safetensors")},
            "evaluations": {p for p in reads if f"{os.sep}evaluations{os.sep}" in p and p.endswith(".json")}}


def _count(n: int, what: str) -> str:
    return f"{n} {what}" if n == 1 else f"{n} {what}s"


def _what_it_will_use(stem: str, book_dir: Path, now: dict) -> str:
    """What a chapter is about to train or reuse, going by what its last run here read."""
    try:
        last = _read_work(read_json(_stamp_path(stem, book_dir))["inputs"]["reads"])
    except (FileNotFoundError, ArtifactError, KeyError, TypeError):
        return "no earlier run in this book: it trains and plays what it needs"
    have = {kind: len(last[kind] & now[kind]) for kind in last}
    return (f"its last run read {_count(len(last['models']), 'trained model')} ({have['models']} here to reuse) "
            f"and {_count(len(last['evaluations']), 'evaluation')} ({have['evaluations']} here)")


def _what_it_did(stem: str, book_dir: Path, before: dict, after: dict) -> str:
    """What a chapter's run trained and played, and what it reused of what was there before."""
    read = _read_work(read_json(_stamp_path(stem, book_dir))["inputs"]["reads"])
    made = {kind: len(after[kind] - before[kind]) for kind in after}
    reused = {kind: len(read[kind] & before[kind]) for kind in read}
    return (f"{_count(made['models'], 'model')} trained, {reused['models']} reused; "
            f"{_count(made['evaluations'], 'evaluation')} played, {reused['evaluations']} reused")


def write_status_page(book_dir: str | os.PathLike = BOOK_DIR) -> Path:
    """Write the execution-status page (``<book>/status.md``) from the chapters' stamps:
    for each chapter, how its published page was made. Returns the page."""
    book_dir = Path(book_dir)
    head = ["chapter", "profile", "seed", "other parameters", "wall time (s)", "engine", "dkrc_lib", "git commit",
            "finished (UTC)"]
    lines = [
        "(status)=",
        "# How each chapter ran",
        "",
        "Every chapter of this build was executed by papermill (`python -m dkrc_lib run`); this page is",
        "written from the record each run leaves beside its page, just before the book is built. A chapter",
        "whose inputs had not changed since its last run was not executed again: its row is that run's.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for stem in chapters():
        try:
            run = read_json(_stamp_path(stem, book_dir))["run"]
        except (ArtifactError, KeyError, TypeError):
            run = {}
        others = {k: v for k, v in (run.get("parameters") or {}).items() if k not in ("profile", "seed")}
        cells = [
            f"{{doc}}`chapters/{stem}`",
            run.get("profile", "unknown"),
            run.get("seed", "unknown"),
            ", ".join(f"`{k}={v}`" for k, v in others.items()) or "none",
            f"{run['seconds']:.1f}" if isinstance(run.get("seconds"), (int, float)) else "unknown",
            run.get("engine", "unknown"),
            run.get("library_version", "unknown"),
            f"`{run['commit']}`" if run.get("commit") else "unknown",
            str(run.get("finished", "unknown")).replace("T", " ").replace("+00:00", "")[:16],
        ]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    seconds = [read_json(_stamp_path(s, book_dir)).get("run", {}).get("seconds")
               for s in chapters() if _stamp_path(s, book_dir).exists()]
    total = sum(x for x in seconds if isinstance(x, (int, float)))
    lines += ["", f"The chapters' wall times add up to {total:.0f} s ({total / 60:.1f} min). A commit marked * "
              "had local changes to the library, the notebooks or the paper's values when the chapter ran.", ""]
    paths = sorted({str(read_json(_stamp_path(s, book_dir)).get("run", {}).get("numerics", "not recorded"))
                    for s in chapters() if _stamp_path(s, book_dir).exists()})
    lines += ["The numeric libraries' code paths the chapters ran on (`dkrc_lib.numerics`; the README's "
              "*The same numbers on any machine*):", ""] + [f"- `{p}`" for p in paths] + [""]
    env = write_environment(book_dir)
    lines += [f'The environment of this build (the processor, the numeric paths, every package of the lock and '
              f'its version): <a href="{env.relative_to(book_dir).as_posix()}" download>environment.txt</a>.', ""]
    page = book_dir / STATUS_PAGE
    page.write_text("\n".join(lines), encoding="utf-8")
    return page


def write_environment(book_dir: str | os.PathLike = BOOK_DIR) -> Path:
    """Write ``<book>/_static/downloads/environment.txt``: the processor, Python, the numeric
    libraries' paths in this process (:func:`dkrc_lib.numerics.report`) and the lock's pinned
    packages, for the status page to link. Returns the file."""
    import platform

    from .. import numerics

    lock = REPO_ROOT / "environment.lock"
    pins = [line for line in lock.read_text(encoding="utf-8").splitlines()
            if line and not line.startswith((" ", "#"))] if lock.exists() else ["(no environment.lock)"]
    text = [f"processor: {numerics._cpu_name()} ({platform.machine()}, {os.cpu_count()} cores)",
            f"python: {platform.python_version()}",
            *(f"numerics {k}: {v}" for k, v in numerics.report().items()),
            "", "packages (environment.lock):", *pins, ""]
    path = Path(book_dir) / DOWNLOADS / "environment.txt"
    atomic_write_bytes(path, "\n".join(text).encode())
    return path


def build_book(book_dir: str | os.PathLike = BOOK_DIR, strict: bool = True) -> Path:
    """Build the Jupyter Book (strict: any warning fails); returns the path of index.html.

    A build that follows one that did not end (killed, or failed) starts from an empty ``_build``.

    Raises
    ------
    FileNotFoundError
        If a chapter has not been executed, or its last run failed.
    BuildFailed
        With the build's first warnings, if the build fails.
    """
    book_dir = Path(book_dir)
    missing = [s for s in chapters() if not (book_dir / "chapters" / f"{s}.ipynb").exists()]
    if missing:
        failed = [s for s in missing if (book_dir / "_failed" / f"{s}.ipynb").exists()]
        detail = f"; the last run of {', '.join(failed)} failed (see {book_dir / '_failed'})" if failed else ""
        raise FileNotFoundError(
            f"chapters not executed yet: {', '.join(missing)}{detail} (run `python -m dkrc_lib run` first)"
        )
    write_status_page(book_dir)
    building = book_dir / "_build" / _BUILDING
    if building.exists():  # the last build was killed: Sphinx's saved state may be half written
        shutil.rmtree(book_dir / "_build")
    building.parent.mkdir(parents=True, exist_ok=True)
    building.write_text(f"{os.getpid()}\n")
    exe = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(exe if exe.exists() else "jupyter-book"), "build", str(book_dir)]
    if strict:
        cmd += ["-W", "-n", "--keep-going"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    sys.stdout.write(result.stdout[-2000:] if result.returncode == 0 else "")
    if result.returncode != 0:
        lines = re.sub(r"\x1b\[[0-9;]*m", "", result.stdout + "\n" + result.stderr).splitlines()
        warnings = [ln for ln in lines if re.search(r"\b(WARNING|ERROR|CRITICAL)\b", ln)]
        shown = "\n".join(warnings[:10]) or "\n".join(lines[-10:])
        more = f"\n... and {len(warnings) - 10} more" if len(warnings) > 10 else ""
        raise BuildFailed(f"the book did not build ({len(warnings)} warnings or errors):\n{shown}{more}")
    index = book_dir / "_build" / "html" / "index.html"
    if not index.exists():
        raise BuildFailed(f"the build wrote no {index}")
    building.unlink()
    return index.resolve()

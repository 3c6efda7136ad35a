"""Executing the chapters: MyST notebooks -> papermill-executed notebooks in the book folder.

:func:`run_chapters` checks every chapter name and parameter first, then converts each chapter
with jupytext and executes it with papermill; only a chapter that ran to the end is published as
``<book>/chapters/<stem>.ipynb`` (with the injected cell hidden), with the fingerprint of its
inputs (:mod:`.inputs`) in its stamp (:func:`~.layout.stamp_path`); a later :func:`run_chapters`
skips a chapter whose inputs are unchanged. The stamp also says how the page was made (profile,
seed, wall time, library version, git commit, date), which :func:`.status.write_status_page`
turns into the book's execution-status page. While a chapter runs, papermill's bar shows which
cell runs and for how long. A chapter that fails is kept as ``<book>/_failed/<stem>.ipynb`` and
its page is removed, so :func:`.build.build_book` refuses to build until it has run.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..artifacts import ArtifactError, read_json, write_json
from ..config import check_choice, check_int
from ..paths import REPO_ROOT, artifacts_dir, results_dir
from ..profiles import get_profile
from ..reads import READS_ENV, modules_of, reads_of
from . import kernel, layout
from .inputs import fingerprint
from .layout import (BOOK_DIR, BOOK_DIR_ENV, PARAMETERS_ENV, chapter_parameters, plan_parameters, prepare_book_dir,
                     resolve_chapters, stamp_path, timing_path)
from .parameters import check_parameters

__all__ = [
    "KERNEL_ENV",
    "PROGRESS_ENV",
    "BUILDS_ON",
    "ChapterFailed",
    "progress_seconds",
    "run_chapter",
    "is_up_to_date",
    "run_chapters",
    "read_timings",
    "run_record",
]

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
    stamp = stamp_path(stem, book_dir)
    stamp.unlink(missing_ok=True)
    notebook = jupytext.read(layout.NOTEBOOK_DIR / f"{stem}.md")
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
                       "inputs": fingerprint(layout.NOTEBOOK_DIR / f"{stem}.md", parameters, reads, modules),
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
        stamp = read_json(stamp_path(stem, book_dir))
        recorded = stamp["inputs"]
        reads, modules = list(recorded["reads"]), list(recorded["modules"])
    except (ArtifactError, KeyError, TypeError):
        return False
    return fingerprint(layout.NOTEBOOK_DIR / f"{stem}.md", parameters, reads, modules) == recorded


def read_timings(profile: str, stems: list[str]) -> dict[str, float | None]:
    """The wall time (seconds) of the last execution of each chapter of ``stems`` in this profile,
    as recorded by :func:`run_chapters` (None for a chapter never run). The report shows them."""
    from ..reads import record_read

    out = {}
    for stem in stems:
        path = timing_path(profile, stem)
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
    write_json(timing_path(profile, stem), {"chapter": stem, "seconds": round(seconds, 1)})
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
        last = _read_work(read_json(stamp_path(stem, book_dir))["inputs"]["reads"])
    except (FileNotFoundError, ArtifactError, KeyError, TypeError):
        return "no earlier run in this book: it trains and plays what it needs"
    have = {kind: len(last[kind] & now[kind]) for kind in last}
    return (f"its last run read {_count(len(last['models']), 'trained model')} ({have['models']} here to reuse) "
            f"and {_count(len(last['evaluations']), 'evaluation')} ({have['evaluations']} here)")


def _what_it_did(stem: str, book_dir: Path, before: dict, after: dict) -> str:
    """What a chapter's run trained and played, and what it reused of what was there before."""
    read = _read_work(read_json(stamp_path(stem, book_dir))["inputs"]["reads"])
    made = {kind: len(after[kind] - before[kind]) for kind in after}
    reused = {kind: len(read[kind] & before[kind]) for kind in read}
    return (f"{_count(made['models'], 'model')} trained, {reused['models']} reused; "
            f"{_count(made['evaluations'], 'evaluation')} played, {reused['evaluations']} reused")

"""The read log of a running chapter (dkrc_lib.reads), and what a Ray task of it collects instead."""

from dkrc_lib import paths, reads


def test_a_pipeline_run_logs_what_it_reads_and_a_data_root_logs_nothing(tmp_path, monkeypatch):
    log = tmp_path / "reads.txt"
    monkeypatch.setenv(reads.READS_ENV, str(log))
    reads.record_read(tmp_path / "a.json")
    with paths.data_root(tmp_path / "task"):
        reads.record_read(tmp_path / "task" / "b.json")  # a sweep's task: not the chapter's input
    assert reads.reads_of(log) == [str((tmp_path / "a.json").resolve())]


def test_collected_reads_are_relative_to_the_tasks_folder_and_not_logged(tmp_path, monkeypatch):
    log = tmp_path / "reads.txt"
    monkeypatch.setenv(reads.READS_ENV, str(log))
    root = tmp_path / "task"
    with paths.data_root(root), reads.collect_reads(root) as found:
        reads.record_read(root / "artifacts" / "quick" / "m.json", tmp_path / "elsewhere.json")
    assert found == ["artifacts/quick/m.json", str((tmp_path / "elsewhere.json").resolve())]
    assert not log.exists()
    reads.record_read(tmp_path / "after.json")  # the block is over: the log again
    assert reads.reads_of(log) == [str((tmp_path / "after.json").resolve())]

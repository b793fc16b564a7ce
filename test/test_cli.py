"""The gyropto command line: a job's own import errors surface; a missing job module is named."""

import sys

import pytest

from gyropto_ros import cli


def test_an_import_error_inside_a_job_surfaces_with_the_missing_module(tmp_path, monkeypatch):
    (tmp_path / "broken_job.py").write_text("import no_such_dependency_of_the_job\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli, "JOBS", {"broken": ("broken_job", "a job whose dependency is missing")})
    with pytest.raises(ModuleNotFoundError) as info:
        cli.main(["broken"])
    assert info.value.name == "no_such_dependency_of_the_job"


def test_a_missing_job_module_is_named_not_skipped(monkeypatch):
    monkeypatch.setattr(cli, "JOBS", {"ghost": ("gyropto_ros.jobs.no_such_job", "a job that is not installed")})
    with pytest.raises(SystemExit, match=r"^gyropto: the module of job 'ghost', gyropto_ros.jobs.no_such_job, "
                                         r"is not installed$"):
        cli.main(["ghost"])
    assert "gyropto_ros.jobs.no_such_job" not in sys.modules

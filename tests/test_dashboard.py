"""The dashboard's loggers: where each backend writes, under which name, with which run settings."""

from __future__ import annotations

import csv

from selfexp import dashboard
from selfexp.dashboard import LoggerConfig

NAME = "quadruped__walk_only__seed3"


def test_csv_logger_writes_under_the_run_csv_folder_by_the_callers_name(tmp_path):
    logger = dashboard.make_logger(
        LoggerConfig(backend="csv"), exp_name=NAME, log_dir=tmp_path, config={"seed": 3}
    )
    dashboard.log_metrics(logger, {"train/episode_return": 1.5}, step=10)
    dashboard.finish(logger)
    exp = tmp_path / "csv" / NAME
    with (exp / "scalars" / "train" / "episode_return.csv").open() as f:
        assert [[float(v) for v in row] for row in csv.reader(f)] == [[10.0, 1.5]]
    assert "seed" in (exp / "texts" / "hparams0.txt").read_text()
    assert dashboard.make_logger(LoggerConfig(backend="none"), exp_name=NAME, log_dir=tmp_path) is None


def test_offline_wandb_run_lands_in_the_run_folder_with_its_name_group_tags_and_config(tmp_path, monkeypatch):
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv(
        "WANDB_MODE", "offline"
    )  # restored after the test (the logger sets it for its process)
    monkeypatch.setenv("WANDB_SILENT", "true")
    cfg = LoggerConfig(backend="wandb", mode="auto", tags=["extra"])
    logger = dashboard.make_logger(
        cfg,
        exp_name=NAME,
        log_dir=tmp_path,
        group="g",
        tags=("quadruped",),
        config={"seed": 3},
        job_type="analysis",
    )
    run = logger.experiment
    assert (run.name, run.group, run.job_type, run.project) == (NAME, "g", "analysis", "selfexp")
    assert sorted(run.tags) == ["extra", "quadruped"] and run.config["seed"] == 3
    dashboard.log_metrics(logger, {"train/episode_return": 1.5}, step=10)
    dashboard.finish(logger)
    assert len(list(tmp_path.glob("wandb/offline-run-*/run-*.wandb"))) == 1

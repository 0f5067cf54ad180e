"""The analysis app end to end: library call, Hydra entry point, report in a headless browser."""

from __future__ import annotations

import base64
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from selfexp.analysis import AnalysisConfig, AnalysisError, run_analysis
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.dashboard import LoggerConfig

REPO = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = [
    "comparison_cycles",
    "comparison_delta",
    "fig2_alluvial",
    "fig3_coactivation",
    "fig4_cycles",
    "fig5_change",
    "overlay",
    "s1_tau_sizes",
    "s2_tau_delta",
]
SMALL = dict(
    width=60, self_sizes=(24, 12), dead_units=(0, 4), task_blocks=3, cycles=3, states_per_checkpoint=200
)


def app_env(tmp_path: Path) -> dict:
    env = dict(
        os.environ, PYTHONPATH=str(REPO), WANDB_MODE="offline", WANDB_DIR=str(tmp_path), MPLBACKEND="Agg"
    )
    env.pop("WANDB_API_KEY", None)
    return env


def run_app(args: list[str], tmp_path: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "analysis" / "run.py"), *args],
        cwd=tmp_path,
        env=app_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def two_conditions(tmp_path_factory) -> list[Path]:
    root = tmp_path_factory.mktemp("runs")
    continual = write_synthetic_run(root / "continual", SyntheticSpec(**SMALL, seed=3, shuffle_units=True))
    control = write_synthetic_run(
        root / "control",
        SyntheticSpec(
            **{**SMALL, "cycles": 9}, behaviors=("walk",), structure="none", seed=4, shuffle_units=True
        ),
    )
    return [continual, control]


@pytest.fixture(scope="module")
def analysed(two_conditions, tmp_path_factory):
    cfg = AnalysisConfig(
        runs=[str(p) for p in two_conditions],
        tau_sweep=[0.6, 0.8],
        num_states=3000,
        min_source_cycle=1,
        bootstrap_resamples=500,
        logger=LoggerConfig(backend="none"),
        progress=False,
    )
    return run_analysis(cfg, tmp_path_factory.mktemp("analysis") / "out")


def test_every_output_is_written_and_well_formed(analysed):
    out = analysed.output_dir
    for name in FIGURES:
        data = (out / "figures" / f"{name}.png").read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, name
    stats = json.loads((out / "stats.json").read_text())
    assert stats["taus"] == [0.6, 0.7, 0.8] and stats["layers"] == ["hidden_0", "hidden_1"]
    cont = stats["main"]["conditions"]["continual"]["all"]
    ctrl = stats["main"]["conditions"]["control"]["all"]
    # continual: 8 pairs, 5 with source cycle >= 1 (p003..p007); control: one walk per cycle, 7 of 8 pairs
    assert cont["n"] == 5 and ctrl["n"] == 7
    assert cont["mean"] > 10 and math.isfinite(cont["log10_p"]) and cont["bootstrap"]["low"] > 0
    assert abs(ctrl["mean"]) < cont["mean"] / 2
    # one run per condition: the run-level comparison says it cannot test, and still reports the difference
    test = stats["comparison"]["scopes"]["all"]["tests"]["walk_wiggle_bob - walk_only"]
    assert test["n_a"] == test["n_b"] == 1 and test["diff"] > 10
    assert "too few runs to test" in test["verdict"]
    assert set(stats["timing_s"]) >= {"states", "activations", "zscore_coactivation", "matching", "figures"}
    ckpt_rows = list(csv.DictReader((out / "checkpoints.csv").open()))
    assert len(ckpt_rows) == 2 * 9 * 2 * 3  # runs x checkpoints x layers x tau
    trans_rows = list(csv.DictReader((out / "transitions.csv").open()))
    assert len(trans_rows) == 2 * 8 * 3 * 3  # runs x transitions x (2 layers + all) x tau
    assert (out / ".selfexp-analysis").is_file()


def test_the_report_embeds_every_figure_and_the_config(analysed):
    text = (analysed.output_dir / "report.html").read_text()
    assert len(re.findall(r'<img class="figure"[^>]+src="data:image/png;base64,', text)) == len(FIGURES)
    assert "subnetwork_side: target" in text and "Per-transition table" in text
    assert "http://" not in text and "https://" not in text  # self-contained


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def dump_dom(html: Path, tmp_path: Path) -> str:
    browser = _chromium()
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--dump-dom",
        html.resolve().as_uri(),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout


def decoded_counts(dom: str) -> tuple[int, int]:
    m = re.search(r'id="images-decoded" data-decoded="(-?\d+)" data-total="(\d+)"', dom)
    assert m, "the report's image check did not run"
    return int(m.group(1)), int(m.group(2))


@pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (apt-get install -y chromium)")
def test_report_renders_every_figure_in_headless_chromium(analysed, tmp_path):
    dom = dump_dom(analysed.output_dir / "report.html", tmp_path)
    assert decoded_counts(dom) == (len(FIGURES), len(FIGURES))
    # the same check sees a figure that does not decode
    text = (analysed.output_dir / "report.html").read_text()
    broken = text.replace(
        "data:image/png;base64,", "data:image/png;base64," + base64.b64encode(b"junk").decode(), 1
    )
    (tmp_path / "broken.html").write_text(broken)
    assert decoded_counts(dump_dom(tmp_path / "broken.html", tmp_path)) == (len(FIGURES) - 1, len(FIGURES))


def test_nothing_is_written_when_an_input_is_bad(two_conditions, tmp_path):
    run = tmp_path / "bad"
    shutil.copytree(two_conditions[0], run)
    (run / "phases" / "p004_c01_wiggle_a0" / "actor.safetensors").write_bytes(b"garbage")
    cfg = AnalysisConfig(runs=[str(run)], num_states=500, logger=LoggerConfig(backend="none"), progress=False)
    with pytest.raises(AnalysisError, match="p004_c01_wiggle_a0: corrupt checkpoint"):
        run_analysis(cfg, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # inputs are checked first, outputs created last


def test_hydra_app_runs_a_tau_multirun_and_gathers_s1_s2(two_conditions, tmp_path):
    runs = ",".join(str(p) for p in two_conditions)
    res = run_app(
        [
            "-m",
            f"runs=[{runs}]",
            "tau=0.6,0.8",
            "num_states=2000",
            "min_source_cycle=1",
            "bootstrap_resamples=200",
            "logger=csv",
            "progress=false",
            f"runs_root={tmp_path / 'runs'}",
        ],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    sweeps = list((tmp_path / "runs" / "analysis").glob("multirun_*"))
    assert len(sweeps) == 1
    for job in ("0", "1"):
        assert (sweeps[0] / job / "report.html").is_file() and (
            sweeps[0] / job / ".selfexp-analysis"
        ).is_file()
    gathered = sweeps[0] / "tau_sweep" / "paper"
    for name in ("s1_tau_sizes.png", "s2_tau_delta.png", "report.html"):
        assert (gathered / name).read_bytes()[:8] == PNG_MAGIC or name.endswith(".html")
    rows = list(csv.DictReader((gathered / "tau_summary.csv").open()))
    assert sorted({float(r["tau"]) for r in rows}) == [0.6, 0.8]


def test_hydra_app_gives_one_line_errors(two_conditions, tmp_path):
    res = run_app([f"runs=[{two_conditions[0]}]", "tau=1.5", "logger=none"], tmp_path)
    assert res.returncode != 0
    assert "analysis: tau=1.5 is outside (0, 1]" in res.stderr and "Traceback" not in res.stderr
    res = run_app([f"runs=[{tmp_path / 'nowhere'}]", "logger=none"], tmp_path)
    assert res.returncode != 0 and "no such run directory" in res.stderr and "Traceback" not in res.stderr
    res = run_app(["tua=0.5", "logger=none"], tmp_path)  # a typo fails at start-up with Hydra's own error
    assert res.returncode != 0 and "tua" in res.stderr


def test_app_on_training_smoke_run(smoke_run, tmp_path):
    """The analysis app on a real run of `launch/train.py profile=smoke`, with the dashboard offline."""
    out = tmp_path / "analysis"
    res = run_app(
        [
            f"runs=[{smoke_run}]",
            "min_source_cycle=0",
            "num_states=5000",
            "bootstrap_resamples=200",
            "logger=wandb",
            "logger.mode=offline",
            "progress=false",
            f"hydra.run.dir={out}",
        ],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    stats = json.loads((out / "stats.json").read_text())
    assert stats["robot"] and stats["runs"][0]["checkpoints"] >= 2
    # the analysis folder keeps what the app said
    assert f"analysis: wrote {out / 'report.html'}" in (out / "run.log").read_text()
    for name in FIGURES[:7]:
        assert (out / "figures" / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    for r in csv.DictReader((out / "checkpoints.csv").open()):
        assert int(r["alive"]) + int(r["dead"]) == int(r["units"])
        assert int(r["self_size"]) + int(r["task_size"]) == int(r["alive"]) > 0
        for key in ("self_persistence", "task_persistence"):
            assert r[key] == "nan" or 0.0 <= float(r[key]) <= 1.0
    for r in csv.DictReader((out / "transitions.csv").open()):
        assert r["delta"] == "nan" or -100.0 <= float(r["delta"]) <= 100.0
    assert list(out.glob("wandb/offline-run-*")), "no offline W&B run was written"


def test_default_min_source_cycle_is_30_percent_of_the_cycles():
    from types import SimpleNamespace

    from selfexp.analysis.subnetwork_job import default_min_source_cycle

    def structure(cycles):
        return SimpleNamespace(
            checkpoints=[SimpleNamespace(ckpt=SimpleNamespace(cycle=c)) for c in range(cycles)]
        )

    assert default_min_source_cycle(structure(50)) == 15
    assert default_min_source_cycle(structure(10)) == 3
    assert default_min_source_cycle(structure(2)) == 0

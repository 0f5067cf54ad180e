"""Every value the analysis logs reaches the offline W&B run (read back from its .wandb file)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from tests.conftest import app_env

REPO = Path(__file__).resolve().parents[1]
SMALL = dict(
    width=40, self_sizes=(16, 8), dead_units=(0, 2), task_blocks=2, cycles=3, states_per_checkpoint=120
)


def wandb_records(path: Path):
    """The records of a .wandb file: W&B's LevelDB-log framing (32 KiB blocks, 7-byte chunk headers) of
    `wandb_internal_pb2.Record` messages, parsed with wandb's own protobuf classes."""
    from wandb.proto import wandb_internal_pb2 as pb

    data = path.read_bytes()
    assert data[:4] == b":W&B"
    pos, block, buf = 7, 32768, b""
    while pos + 7 <= len(data):
        if block - pos % block < 7:  # a block's tail too short for a header is padding
            pos += block - pos % block
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        buf += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # FULL or LAST chunk: one record is complete
            rec = pb.Record()
            rec.ParseFromString(buf)
            yield rec
            buf = b""


def _key(item) -> str:
    return item.key or "/".join(item.nested_key)


@pytest.fixture(scope="module")
def offline_job(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dash")
    runs = [
        write_synthetic_run(tmp / "runs" / "walk_wiggle_bob" / f"seed_{s}", SyntheticSpec(**SMALL, seed=s))
        for s in range(2)
    ] + [
        write_synthetic_run(
            tmp / "runs" / "walk_only" / f"seed_{s}",
            SyntheticSpec(**{**SMALL, "cycles": 6}, behaviors=("walk",), structure="none", seed=9 + s),
        )
        for s in range(2)
    ]
    out = tmp / "out"
    res = subprocess.run(
        [
            sys.executable,
            str(REPO / "analysis" / "run.py"),
            f"runs=[{','.join(map(str, runs))}]",
            "tau_sweep=[0.6,0.8]",
            "num_states=800",
            "min_source_cycle=1",
            "bootstrap_resamples=0",
            "progress=false",
            "logger=wandb",
            "logger.mode=offline",
            f"hydra.run.dir={out}",
        ],
        cwd=tmp,
        env=app_env(MPLBACKEND="Agg", WANDB_SILENT="false"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    (wandb_file,) = out.glob("wandb/offline-run-*/run-*.wandb")
    history, summary = [], {}
    for rec in wandb_records(wandb_file):
        kind = rec.WhichOneof("record_type")
        if kind == "history":
            history.append({_key(i): json.loads(i.value_json) for i in rec.history.item})
        elif kind == "summary":
            summary.update({_key(i): json.loads(i.value_json) for i in rec.summary.update})
    return res, json.loads((out / "stats.json").read_text()), history, summary, out


def test_wandb_drops_nothing(offline_job):
    res, *_ = offline_job
    assert "Tried to log to step" not in res.stdout + res.stderr


def test_history_steps_are_monotone_and_hold_every_tau_and_figure(offline_job):
    _, stats, history, _, out = offline_job
    steps = [row["_step"] for row in history if "_step" in row]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert sorted(row["tau_sweep/tau"] for row in history if "tau_sweep/tau" in row) == stats["taus"]
    logged = {k.split("/")[1] for row in history for k in row if k.startswith("figures/")}
    assert logged == {p.stem for p in (out / "figures").glob("*.png")} and len(logged) >= 7


def test_summary_holds_the_comparison_and_the_s6_statistics(offline_job):
    _, stats, _, summary, _ = offline_job
    for scope, sc in stats["comparison"]["scopes"].items():
        t = sc["tests"]["walk_wiggle_bob - walk_only"]
        assert summary[f"comparison/{scope}/walk_wiggle_bob-walk_only/diff"] == pytest.approx(t["diff"])
        assert summary[f"comparison/{scope}/walk_wiggle_bob-walk_only/p"] == pytest.approx(t["p"])
        mean = sc["summary"]["walk_only"]["delta"]["mean"]
        assert summary[f"comparison/{scope}/walk_only/delta"] == pytest.approx(mean)
    s = stats["main"]["conditions"]["continual"]["all"]
    assert summary["analysis/continual/all/delta_mean"] == pytest.approx(s["mean"])
    assert summary["analysis/continual/all/delta_n"] == s["n"]

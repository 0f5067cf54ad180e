"""The typed run contract (selfexp.records): what a run's manifest, phases and transfer block are, read from and
written back to JSON without loss, and the one-line refusal of a record that lacks a key or has the wrong type."""

from __future__ import annotations

import copy
import json

import pytest

from selfexp import rundir
from selfexp.records import PhaseRecord, RunDirError, RunManifest, TransferEntry, TransferMeta, TransferRecord

TRANSFER = {
    "intervention": "freeze_self",
    "family": "freeze",
    "seed": 1,
    "source_run": "/runs/quadruped/walk_wiggle_bob/demo/seed_0",
    "budget_env_steps": 320,
    "transfers": [{"source_checkpoint": "phases/p005_c01_bob_a0", "target": "walk"}],
}


def _manifest(smoke_run) -> dict:
    return json.loads((smoke_run / rundir.MANIFEST).read_text())


def test_a_trained_runs_manifest_reads_as_records_and_writes_back_unchanged(smoke_run):
    d = _manifest(smoke_run)
    m = rundir.read_run(smoke_run)
    assert m.to_dict() == d
    assert m.status == "finished" and m.finished and not m.is_transfer and m.transfer is None
    assert [p.behavior for p in m.phases] == [p["behavior"] for p in d["phases"]]
    assert all(isinstance(p, PhaseRecord) for p in m.phases)
    first = m.phases[0]
    assert first.attempts[0].seed == d["phases"][0]["attempts"][0]["seed"]
    assert first.last_checkpoint == d["phases"][0]["checkpoint"]
    # keys the record does not type are carried verbatim (the resume state, random returns, ...)
    assert (
        m.extra["random_returns"] == d["random_returns"]
        and first.extra["env_steps"] == d["phases"][0]["env_steps"]
    )


def test_a_transfer_block_is_a_typed_record_both_ways(smoke_run):
    d = _manifest(smoke_run) | {"transfer": TRANSFER}
    m = RunManifest.from_dict(d)
    assert m.is_transfer and isinstance(m.transfer, TransferRecord)
    assert m.transfer.transfers == (TransferEntry("phases/p005_c01_bob_a0", "walk"),)
    assert m.to_dict() == d
    # the training app writes the block from the record; the analysis reads it back as the same record
    written = TransferRecord(**{k: v for k, v in TRANSFER.items() if k != "transfers"},
                             transfers=(TransferEntry("phases/p005_c01_bob_a0", "walk"),)).to_dict()  # fmt: skip
    assert written == TRANSFER and TransferRecord.from_dict(written, "transfer") == m.transfer


def test_optional_keys_absent_or_null_stay_as_they_were(smoke_run):
    d = _manifest(smoke_run)
    d["phases"][0].pop("outcome", None)
    d["phases"][1]["outcome"] = None
    d["transfer"] = None
    d["a_later_key"] = {"kept": [1, 2]}
    back = RunManifest.from_dict(copy.deepcopy(d)).to_dict()
    assert back == d and "outcome" not in back["phases"][0] and back["phases"][1]["outcome"] is None


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("seed"), "manifest.json: manifest is missing key 'seed'"),
        (lambda d: d.update(next_phase="3"), "manifest key 'next_phase' should be int, not str"),
        (lambda d: d.update(seed=True), "manifest key 'seed' should be int, not bool"),
        (
            lambda d: d["phases"][1]["attempts"][0].pop("checkpoint"),
            "manifest phases[1] attempts[0] is missing key 'checkpoint'",
        ),  # fmt: skip
        (
            lambda d: d.update(transfer={**TRANSFER, "family": None}),
            "manifest transfer key 'family' should be str, not NoneType",
        ),  # fmt: skip
        (
            lambda d: d.update(transfer={k: v for k, v in TRANSFER.items() if k != "source_run"}),
            "manifest transfer is missing key 'source_run'",
        ),  # fmt: skip
        (
            lambda d: d.update(transfer={**TRANSFER, "transfers": [{"target": "walk"}]}),
            "manifest transfer transfers[0] is missing key 'source_checkpoint'",
        ),  # fmt: skip
        (lambda d: d.update(kind="something-else"), "not a selfexp run manifest (kind='something-else')"),
        (
            lambda d: d.update(schema_version=9),
            "schema version 9 is not supported (this selfexp reads versions 1, 2)",
        ),
    ],
)
def test_a_record_missing_a_key_or_of_the_wrong_type_is_one_line_naming_it(smoke_run, edit, message):
    d = _manifest(smoke_run)
    edit(d)
    with pytest.raises(RunDirError) as err:
        RunManifest.from_dict(d)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_transfer_attempts_meta_is_checked_where_it_is_read():
    meta = {"source_cycle": 1, "source_behavior": "bob", "target": "walk", "intervention": "freeze_self",
            "return_history": [[160, 1.0]], "seed": 7, "env_steps": 320}  # fmt: skip
    record = TransferMeta.from_dict(meta, "meta.json:")
    assert (record.source_cycle, record.seed, record.source_checkpoint) == (1, 7, None)
    assert record.to_dict() == meta
    with pytest.raises(RunDirError, match=r"meta.json: is missing key 'target'"):
        TransferMeta.from_dict({k: v for k, v in meta.items() if k != "target"}, "meta.json:")
    with pytest.raises(RunDirError, match=r"key 'source_cycle' should be int, not str"):
        TransferMeta.from_dict(meta | {"source_cycle": "1"}, "meta.json:")

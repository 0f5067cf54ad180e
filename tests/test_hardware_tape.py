"""Tape format and calibration files: round trips, validation errors, and the bundled data."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hardware_fixtures import JOINTS, calibration, expected_counts, sine_tape, write_calibration

import robot_assets
from selfexp.hardware.calibration import bundled_calibration_path, load_calibration
from selfexp.hardware.errors import CalibrationError, TapeError
from selfexp.hardware.tape import SCHEMA_VERSION, Tape, bundled_tape_path, load_tape, save_tape
from selfexp.io import load_npz

REPO = Path(__file__).resolve().parents[1]


def test_tape_roundtrip_and_plain_arrays(tmp_path):
    tape = sine_tape()
    path = save_tape(tmp_path / "t.npz", tape)
    back = load_tape(path)
    assert back.joint_names == tape.joint_names and back.dt == tape.dt
    np.testing.assert_array_equal(back.q, tape.q)
    raw = load_npz(path)  # allow_pickle=False
    assert set(raw) == {"joint_names", "dt", "q", "meta"}
    meta = json.loads(str(raw["meta"]))
    assert meta["schema_version"] == SCHEMA_VERSION and meta["kind"] == "selfexp-tape"
    assert {"robot", "source_checkpoint", "created"} <= set(meta)


def test_nan_frame_is_named(tmp_path):
    q = sine_tape().q.copy()
    q[7, 2] = np.nan
    with pytest.raises(TapeError, match="frame 7, joint c_ankle: angle is nan"):
        Tape(JOINTS, 0.02, q)


def write_raw(path, **arrays):
    base = {
        "joint_names": np.array(JOINTS),
        "dt": np.array(0.02),
        "q": np.zeros((5, 3)),
        "meta": np.array(json.dumps({"schema_version": SCHEMA_VERSION})),
    }
    base.update(arrays)
    np.savez(path, **{k: v for k, v in base.items() if v is not None})
    return path


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"q": np.zeros((5, 2))}, r"q must be a numeric \(frames x 3\) array"),
        ({"q": np.zeros((0, 3))}, r"q must be a numeric"),
        ({"dt": np.array(0.0)}, "dt must be a positive number"),
        ({"dt": np.array([0.02, 0.02])}, "dt must be a scalar float"),
        ({"joint_names": np.array(["a", "a", "b"])}, "non-empty and unique"),
        ({"meta": np.array(json.dumps({"schema_version": 2}))}, "tape schema version 2 is not supported"),
        ({"meta": np.array("{not json")}, "meta is not JSON"),
        ({"q": None}, "not a tape .missing q"),
        ({"q": np.full((5, 3), np.inf)}, "frame 0, joint a_hip: angle is inf"),
    ],
)
def test_malformed_tapes_are_refused(tmp_path, arrays, match):
    with pytest.raises(TapeError, match=match):
        load_tape(write_raw(tmp_path / "bad.npz", **arrays))


def test_missing_and_corrupt_tape_files(tmp_path):
    with pytest.raises(TapeError, match="file not found"):
        load_tape(tmp_path / "nope.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(TapeError, match="corrupt or unreadable"):
        load_tape(tmp_path / "junk.npz")


def test_calibration_roundtrip_and_mapping(tmp_path):
    cal = load_calibration(write_calibration(tmp_path / "c.yaml"))
    assert cal.joints == JOINTS and cal.ids == (1, 2, 3)
    tape = sine_tape()
    np.testing.assert_array_equal(cal.to_counts(tape.q, tape.joint_names), expected_counts(tape, cal))
    assert (cal.to_counts(tape.q, tape.joint_names)[0] == 500).all()  # frame 0 is the neutral pose


def test_mapping_follows_joint_names_not_column_order():
    cal = calibration()
    tape = sine_tape()
    flipped = Tape(tape.joint_names[::-1], tape.dt, tape.q[:, ::-1])
    np.testing.assert_array_equal(
        cal.to_counts(flipped.q, flipped.joint_names), cal.to_counts(tape.q, tape.joint_names)
    )


def test_wrong_joints_are_named():
    with pytest.raises(CalibrationError, match="tape lacks c_ankle; calibration has no servo for z_knee"):
        calibration().column_order(("a_hip", "b_hip", "z_knee"))


def edit(entry_update=None, top_update=None, drop=None):
    data = calibration().to_dict()
    data["servos"][1].update(entry_update or {})
    if drop:
        del data["servos"][1][drop]
    data.update(top_update or {})
    return data


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (edit({"sign": 0}), r"joint 'b_hip' \(servo 2\): sign must be 1 or -1"),
        (edit({"neutral": 900}), "neutral 900 is outside its window"),
        (edit({"min": 800}), "window min=800 max=700"),
        (edit({"max": 1200}), "window min=300 max=1200"),
        (edit({"id": 1}), "id 1 appears twice"),
        (edit({"id": 254}), r"id must be in 0..253"),
        (edit({"counts_per_rad": -3.0}), "counts_per_rad must be a positive number"),
        (edit({"counts_per_rad": "fast"}), "counts_per_rad must be a number"),
        (edit({"neutral": 500.5}), "neutral must be an integer"),
        (edit({"offset": 3}), r"servos\[1\]: unknown key\(s\) offset"),
        (edit(drop="min"), r"servos\[1\] \(b_hip\): missing key\(s\) min"),
        (edit(top_update={"schema_version": 9}), "schema_version 9 is not supported"),
        (edit(top_update={"servos": {}}), "servos must be a list"),
        (edit(top_update={"extra": 1}), r"unknown key\(s\) extra"),
    ],
)
def test_calibration_errors_are_clear(tmp_path, data, match):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError, match=match):
        load_calibration(path)


def test_calibration_file_errors(tmp_path):
    with pytest.raises(CalibrationError, match="calibration file not found"):
        load_calibration(tmp_path / "none.yaml")
    (tmp_path / "bad.yaml").write_text("servos: [\n")
    with pytest.raises(CalibrationError, match="not valid YAML"):
        load_calibration(tmp_path / "bad.yaml")


def test_bundled_calibration_covers_quadruped_hw():
    hw = robot_assets.constants("quadruped_hw")
    cal = load_calibration(bundled_calibration_path())
    assert cal.robot == hw.NAME and cal.joints == hw.JOINT_NAMES
    for s in cal.servos:
        assert s.counts_per_rad == pytest.approx(hw.SERVO_COUNTS_PER_RAD, rel=1e-6)


def test_bundled_demo_tape_is_what_the_generator_makes():
    spec = importlib.util.spec_from_file_location(
        "make_demo_tape", REPO / "hardware_replay" / "make_demo_tape.py"
    )
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    made, bundled = gen.demo_tape(), load_tape(bundled_tape_path())
    assert bundled.joint_names == made.joint_names and bundled.dt == made.dt
    np.testing.assert_allclose(bundled.q, made.q, rtol=0, atol=1e-12)
    hw = robot_assets.constants("quadruped_hw")
    for j, name in enumerate(bundled.joint_names):
        lo, hi = hw.JOINT_RANGES[name]
        assert lo < bundled.q[:, j].min() and bundled.q[:, j].max() < hi, name
    np.testing.assert_allclose(bundled.q[0], bundled.q[-1], atol=1e-9)  # starts and ends at rest

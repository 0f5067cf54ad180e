"""The end-of-run table shows each phase's return beside a random policy's, status and steps."""

from __future__ import annotations

from selfexp.training.runner import summary_table


def test_summary_table_lists_phases_with_random_returns():
    manifest = {
        "random_returns": {"walk": 31.0, "wiggle": -228.9},
        "phases": [
            {"index": 0, "cycle": 0, "behavior": "walk", "outcome": "success", "attempts": [{}],
             "env_steps": 480, "final_return": 35.72},
            {"index": 1, "cycle": 0, "behavior": "wiggle", "outcome": "reverted", "attempts": [{}, {}, {}],
             "env_steps": 1440, "final_return": -300.0},
        ],
    }  # fmt: skip
    lines = summary_table(manifest).splitlines()
    assert lines[0].split() == ["phase", "cycle", "behavior", "status", "attempts", "env_steps", "return",
                                "random_return"]  # fmt: skip
    assert lines[2].split() == ["0", "0", "walk", "success", "1", "480", "35.7", "31.0"]
    assert lines[3].split() == ["1", "0", "wiggle", "reverted", "3", "1440", "-300.0", "-228.9"]

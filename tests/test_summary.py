"""The end-of-run table: each phase's status, best, final and kept attempt, steps and a random policy's return."""

from __future__ import annotations

from selfexp.training.summary import summary_table


def test_summary_table_lists_phases_with_best_final_and_kept_attempts_and_random_returns():
    manifest = {
        "random_returns": {"walk": 31.0, "wiggle": -228.9},
        "phases": [
            {"index": 0, "cycle": 0, "behavior": "walk", "outcome": "success", "checkpoint": "phases/p0_a0",
             "attempts": [{"attempt": 0, "final_return": 35.72, "checkpoint": "phases/p0_a0"}],
             "env_steps": 480, "final_return": 35.72},
            {"index": 1, "cycle": 0, "behavior": "wiggle", "outcome": "reverted", "checkpoint": None,
             "attempts": [{"attempt": 0, "final_return": -310.0, "checkpoint": "phases/p1_a0"},
                          {"attempt": 1, "final_return": -290.04, "checkpoint": "phases/p1_a1"},
                          {"attempt": 2, "final_return": -300.0, "checkpoint": "phases/p1_a2"}],
             "env_steps": 1440, "final_return": -300.0},
        ],
    }  # fmt: skip
    lines = summary_table(manifest).splitlines()
    assert lines[0].split() == ["phase", "cycle", "behavior", "status", "attempts", "best", "final", "kept",
                                "env_steps", "random_return"]  # fmt: skip
    assert lines[2].split() == ["0", "0", "walk", "success", "1", "a0:35.7", "a0:35.7", "a0", "480", "31.0"]
    assert lines[3].split() == [
        "1", "0", "wiggle", "reverted", "3", "a1:-290.0", "a2:-300.0", "none", "1440", "-228.9",
    ]  # fmt: skip

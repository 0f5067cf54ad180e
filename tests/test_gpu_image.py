"""The GPU image's install (requirements/gpu-image.txt, benchmarks/gpu_wheelhouse.py, docs/gpu.md): the training
app runs without the packages the wheelhouse leaves out, and its installer refuses what it should in one line."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT, app_env

# what the wheelhouse does not carry: the arm's Meta-World (and its gymnasium), the XML builders' dm-control,
# wandb and the servo bus's pyserial
LEFT_OUT = ("metaworld", "gymnasium", "dm_control", "wandb", "serial")
BLOCK = f"import sys\nfor m in {LEFT_OUT!r}:\n    sys.modules[m] = None  # import m now raises ImportError\n"


def _python(code: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=app_env(), capture_output=True, text=True, timeout=300
    )


def test_the_legged_robots_step_and_the_training_app_starts_without_what_the_wheelhouse_leaves_out(tmp_path):
    step = BLOCK + (
        "import torch\nfrom selfexp.envs import make_env\n"
        "env = make_env('quadruped', 'walk', num_envs=2)\ntd = env.reset()\n"
        "td['action'] = torch.zeros(2, 8)\nprint(env.step(td)['next', 'observation'].shape)\n"
    )
    proc = _python(step, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "torch.Size([2, 36])" in proc.stdout
    app = BLOCK + (
        f"import runpy\nsys.argv = ['train.py', '--help']\n"
        f"runpy.run_path({str(ROOT / 'launch' / 'train.py')!r}, run_name='__main__')\n"
    )
    proc = _python(app, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "profile" in proc.stdout


def _install(wheelhouse, target) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "benchmarks/gpu_wheelhouse.py",
        "install",
        str(wheelhouse),
        "--target",
        str(target),
    ]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)


def test_the_installer_refuses_a_missing_wheelhouse_and_a_target_holding_other_files_in_one_line(tmp_path):
    (tmp_path / "wheelhouse").mkdir()
    proc = _install(tmp_path / "wheelhouse", tmp_path / "site")
    assert proc.returncode != 0 and proc.stderr.strip().count("\n") == 0
    assert proc.stderr.startswith(f"install: {tmp_path / 'wheelhouse'} lacks the wheel of torchrl==")
    assert not (tmp_path / "site").exists()
    # someone's folder is never emptied for the wheels
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "keep.txt").write_text("mine")
    proc = _install(tmp_path / "wheelhouse", tmp_path / "site")
    assert (
        proc.stderr.strip()
        == f"install: --target {tmp_path / 'site'} holds other files; name an empty or new folder"
    )
    assert [p.name for p in (tmp_path / "site").iterdir()] == ["keep.txt"]

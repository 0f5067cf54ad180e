"""The wheels a stock CUDA image lacks (requirements/gpu-image.txt), built here and installed offline there.

    python benchmarks/gpu_wheelhouse.py build wheelhouse      # here, with PyPI: cp312 manylinux x86-64 wheels
    python benchmarks/gpu_wheelhouse.py install wheelhouse [--target /tmp/selfexp-site]   # there, offline
    python benchmarks/gpu_wheelhouse.py check                 # what `install` runs last, in the new environment

`build` downloads exactly the pinned wheels, without their dependencies (each one the image lacks is listed),
for Python 3.12 on manylinux x86-64 (a source-only release, antlr4, is built into its pure-Python wheel here),
removes any other wheel from the folder and prints the sizes against the 64 MiB that may travel with a working
tree. `install` puts them beside the image's own torch, jax and numpy (`pip install --no-index --no-deps`, into
the running interpreter's environment, or into `--target` with the PYTHONPATH to use printed), then `check`s:
the image's packages against the tested ranges of requirements/gpu-image-provided.txt, every carried package's
own requirements, torchrl's C++ extension, `import selfexp` and `python launch/train.py --help` (docs/gpu.md).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CARRIED = ROOT / "requirements" / "gpu-image.txt"
PROVIDED = ROOT / "requirements" / "gpu-image-provided.txt"
# the GPU image's interpreter and platform; the device tool carries at most 64 MiB with the working tree
PYTHON_VERSION = "3.12"
PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64", "any")
CARRY_LIMIT_MIB = 64
# marks an --target folder as this script's, so a later install may replace it
MARKER = ".selfexp-wheelhouse"


def requirements(path: Path) -> list[str]:
    """The requirement lines of a requirements file (comments and blank lines dropped)."""
    lines = (line.split("#", 1)[0].strip() for line in path.read_text().splitlines())
    return [line for line in lines if line]


def _pinned(req: str) -> tuple[str, str]:
    m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([A-Za-z0-9_.]+)", req)
    if not m:
        raise SystemExit(f"{CARRIED.name}: {req!r} is not pinned as name==version")
    return m.group(1), m.group(2)


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def _wheel_for(folder: Path, name: str, version: str) -> list[Path]:
    """The wheels of one release in `folder` (wheel file names normalise the project name to underscores)."""
    return [
        w
        for w in folder.glob("*.whl")
        if _norm(w.name.split("-")[0]) == _norm(name) and w.name.split("-")[1] == version
    ]


def _pip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True)


def _tree_mib() -> float:
    """The size of the files git would send with the working tree (tracked and untracked, not ignored)."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        return 0.0
    files = (ROOT / f for f in out.stdout.split("\0") if f)
    return sum(f.stat().st_size for f in files if f.is_file()) / 2**20


def build(folder: Path) -> None:
    reqs = [_pinned(r) for r in requirements(CARRIED)]
    folder.mkdir(parents=True, exist_ok=True)
    platform_args = [arg for p in PLATFORMS for arg in ("--platform", p)]
    kept: list[Path] = []
    for name, version in reqs:
        found = _wheel_for(folder, name, version)
        if not found:
            spec = f"{name}=={version}"
            r = _pip(
                "download", "--no-deps", "--only-binary=:all:", "--python-version", PYTHON_VERSION,
                "--implementation", "cp", *platform_args, "-d", str(folder), spec,
            )  # fmt: skip
            if r.returncode != 0 and "No matching distribution" in r.stderr:
                # a source-only release: build its wheel here; only a pure-Python one can travel
                r = _pip("wheel", "--no-deps", "--no-binary", name, "-w", str(folder), spec)
            if r.returncode != 0:
                raise SystemExit(f"build: {spec} could not be fetched: {r.stderr.strip().splitlines()[-1]}")
            found = _wheel_for(folder, name, version)
        if len(found) != 1:
            raise SystemExit(f"build: expected one wheel of {name} {version} in {folder}, found {found}")
        if found[0].name.split("-")[-2] not in ("none", "cp312", "abi3"):
            raise SystemExit(f"build: {found[0].name} is not for CPython {PYTHON_VERSION}")
        kept.append(found[0])
    for stale in set(folder.glob("*.whl")) - set(kept):
        stale.unlink()
    sizes = {w.name: w.stat().st_size / 2**20 for w in kept}
    width = max(map(len, sizes))
    for name, mib in sorted(sizes.items(), key=lambda kv: -kv[1]):
        print(f"{name:{width}}  {mib:6.2f} MiB")
    total, tree = sum(sizes.values()), _tree_mib()
    print(
        f"{len(kept)} wheels, {total:.1f} MiB in {folder}; with the working tree ({tree:.1f} MiB): "
        f"{total + tree:.1f} of the {CARRY_LIMIT_MIB} MiB a device call carries"
    )
    if total + tree > CARRY_LIMIT_MIB:
        raise SystemExit(f"build: {total + tree:.1f} MiB would not travel (limit {CARRY_LIMIT_MIB} MiB)")


def install(folder: Path, target: Path | None) -> None:
    reqs = requirements(CARRIED)
    # a fresh --target each time (pip --target leaves an older release's metadata beside a newer one's), so only
    # an empty folder or one this script filled is taken; both refusals come before anything is written
    ours = target is not None and (target / MARKER).exists()
    if target and target.exists() and any(target.iterdir()) and not ours:
        raise SystemExit(f"install: --target {target} holds other files; name an empty or new folder")
    for name, version in map(_pinned, reqs):
        if len(_wheel_for(folder, name, version)) != 1:
            raise SystemExit(
                f"install: {folder} lacks the wheel of {name}=={version}; run `python {Path(__file__).name} "
                f"build {folder}` where PyPI is reachable"
            )
    where = []
    if target:
        if ours:
            shutil.rmtree(target)
        target.mkdir(parents=True)
        (target / MARKER).write_text(f"installed by {Path(__file__).name} from {folder.resolve()}\n")
        where = ["--target", str(target)]
    r = _pip(
        "install",
        "-q",
        "--no-index",
        "--no-deps",
        "--no-cache-dir",
        "--find-links",
        str(folder),
        *where,
        *reqs,
    )
    if r.returncode != 0:
        raise SystemExit(f"install: pip failed:\n{r.stderr.strip()}")
    env = dict(os.environ)
    if target:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(target), str(ROOT), env.get("PYTHONPATH")]))
    print(f"installed {len(reqs)} wheels from {folder}" + (f" into {target}" if target else ""))
    r = subprocess.run([sys.executable, __file__, "check"], env=env)
    if target:
        print(f"use them with: export PYTHONPATH={env['PYTHONPATH']}")
    if r.returncode != 0:
        raise SystemExit(r.returncode)


def check() -> None:
    """The environment this interpreter sees: the image's packages in their tested ranges, the carried ones'
    requirements met, and the training app importable."""
    from importlib import metadata

    from packaging.requirements import Requirement

    def installed(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    problems, warnings = [], []
    print(f"python {sys.version.split()[0]}")
    for line in requirements(PROVIDED):
        req = Requirement(line)
        have = installed(req.name)
        if have is None:
            problems.append(f"{req.name} is missing (the image should hold {line}: {PROVIDED.name})")
        elif not req.specifier.contains(have, prereleases=True):
            warnings.append(f"{req.name} {have} is outside the tested {req.specifier} ({PROVIDED.name})")
        if req.name in ("torch", "jax", "numpy"):
            print(f"{req.name} {have}")
    for name, version in map(_pinned, requirements(CARRIED)):
        have = installed(name)
        if have != version:
            problems.append(f"{name} is {have or 'missing'}, the wheelhouse has {version}")
            continue
        for dep in map(Requirement, metadata.requires(name) or []):
            if dep.marker and not dep.marker.evaluate({"extra": ""}):
                continue
            got = installed(dep.name)
            if got is None or not dep.specifier.contains(got, prereleases=True):
                problems.append(f"{name} {version} needs {dep}, found {got or 'none'}")
    try:
        from torchrl._torchrl import SumSegmentTreeFp32  # noqa: F401  (fails silently on a mismatched torch)
    except ImportError as e:
        problems.append(f"torchrl's C++ extension does not load: {str(e)[:200]}")
    with tempfile.TemporaryDirectory() as tmp:
        for cmd in (["-c", "import selfexp, mujoco.mjx"], [str(ROOT / "launch" / "train.py"), "--help"]):
            r = subprocess.run([sys.executable, *cmd], cwd=tmp, capture_output=True, text=True)
            shown = " ".join(Path(c).name if "/" in c else c for c in cmd)
            print(f"python {shown}: {'ok' if r.returncode == 0 else 'FAILED'}")
            if r.returncode != 0:
                problems.append(f"python {shown} exited {r.returncode}: {r.stderr.strip()[-400:]}")
    for w in warnings:
        print(f"warning: {w}")
    for p in problems:
        print(f"problem: {p}")
    if problems:
        raise SystemExit(1)
    print("check: ok")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="download the wheels into FOLDER (needs PyPI)")
    b.add_argument("folder", type=Path)
    i = sub.add_parser("install", help="install FOLDER's wheels offline, then check")
    i.add_argument("folder", type=Path)
    i.add_argument("--target", type=Path, help="install into this folder instead of the running environment")
    sub.add_parser("check", help="check the running environment")
    a = ap.parse_args()
    if a.cmd == "build":
        build(a.folder)
    elif a.cmd == "install":
        install(a.folder, a.target)
    else:
        check()


if __name__ == "__main__":
    main()

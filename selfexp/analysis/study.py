"""A study preset read by the analysis: `python analysis/run.py +experiment=NAME` analyses all of its runs.

The training app composes `conf/experiment/NAME.yaml` as a Hydra experiment; the analysis only reads its
`study:` block (robot, continual, controls, seeds, tau, min_source_cycle) with OmegaConf, so every value of
a study lives in that one file.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import replace
from pathlib import Path

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from selfexp.analysis.config import AnalysisConfig, VariantConfig
from selfexp.subnet.errors import AnalysisError

EXPERIMENT_DIR = "experiment"
VARIANT_DIR = "variant"
STUDIES_DIR = "studies"
# the analysis settings a study sets unless the command line gives them
STUDY_KEYS = ("tau", "min_source_cycle")


def experiment_argv(argv: Sequence[str]) -> list[str]:
    """Map the training app's `+experiment=NAME` (or `experiment=NAME`) to the analysis key `study=NAME`.

    `experiment` cannot be the key itself: `conf/experiment/` is a config group, so Hydra would read
    `experiment=NAME` as a group choice and compose the training preset into the analysis config.
    """
    return ["study=" + a.split("=", 1)[1] if a.lstrip("+").startswith("experiment=") else a for a in argv]


def available(conf_dir: str | Path) -> list[str]:
    """The study presets under `<conf_dir>/experiment/`."""
    return sorted(p.stem for p in (Path(conf_dir) / EXPERIMENT_DIR).glob("*.yaml"))


def load_study(conf_dir: str | Path, name: str) -> dict:
    """The `study:` block of `<conf_dir>/experiment/<name>.yaml` as plain data; one-line errors otherwise."""
    path = Path(conf_dir) / EXPERIMENT_DIR / f"{name}.yaml"
    if not path.is_file():
        names = ", ".join(available(conf_dir)) or "none"
        raise AnalysisError(f"+experiment={name}: no such study (available: {names})")
    try:
        study = OmegaConf.to_container(OmegaConf.load(path), resolve=False).get("study")
    except (OmegaConfBaseException, OSError, AttributeError) as exc:
        raise AnalysisError(f"{path}: unreadable study preset ({str(exc).splitlines()[0]})") from None
    if not isinstance(study, dict):
        raise AnalysisError(f"{path}: has no `study:` block, so the analysis cannot tell its conditions")
    return study


def study_runs_dir(runs_root: str | Path, name: str) -> Path:
    """Where the training app puts a study's runs: `<runs_root>/studies/<name>/<curriculum>/seed_<n>/`."""
    return Path(runs_root) / STUDIES_DIR / name


def apply_study(
    cfg: AnalysisConfig, conf_dir: str | Path, overridden: Collection[str] = ()
) -> AnalysisConfig:
    """With `study` set: analyse every run of the study, at its tau and min_source_cycle unless overridden."""
    if not cfg.study:
        return cfg
    study = load_study(conf_dir, cfg.study)
    changes: dict = {}
    if not cfg.runs:
        where = study_runs_dir(cfg.runs_root, cfg.study)
        if not where.is_dir():
            raise AnalysisError(
                f"+experiment={cfg.study}: no runs under {where}; launch the study first with "
                f"`python launch/train.py -m +experiment={cfg.study}`"
            )
        changes["runs"] = [str(where)]
    for key in STUDY_KEYS:
        if key not in overridden and study.get(key) is not None:
            changes[key] = study[key]
    # a study's report says whether its verdicts hang on the state pool, the variant or tau
    if "robustness" not in overridden:
        changes["robustness"] = True
    return replace(cfg, **changes)


def load_variants(conf_dir: str | Path) -> list[VariantConfig]:
    """Every variant preset under `<conf_dir>/variant/` (paper, authors_code, ...), for the robustness table."""
    out = []
    for path in sorted((Path(conf_dir) / VARIANT_DIR).glob("*.yaml")):
        try:
            data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
            data.pop("defaults", None)
            out.append(VariantConfig(**data))
        except (OmegaConfBaseException, OSError, TypeError, AttributeError) as exc:
            raise AnalysisError(f"{path}: unreadable variant preset ({str(exc).splitlines()[0]})") from None
    return sorted(out, key=lambda v: v.name != "paper")

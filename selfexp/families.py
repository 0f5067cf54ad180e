"""The intervention families of transfer runs, each said once (docs/interventions.md).

A family is a way of acting on a source checkpoint's units (freeze: their incoming weights never move; lesion:
their weights are redrawn once), its conditions (conf/intervention/<name>.yaml, plus `none`, the unchanged
model, where the family compares against it), the behaviours a source transfers to by default, the analysis'
paired comparisons and its sweep preset (conf/experiment/<family>.yaml). The hooks that do the acting are
training's (selfexp.training.intervention_hooks.HOOKS, keyed by family name); the tests check that every
registered family has one, and that each preset sweeps exactly the family's conditions.
"""

from __future__ import annotations

from dataclasses import dataclass

NONE = "none"  # no intervention: an ordinary run, or a transfer of the unchanged source model


@dataclass(frozen=True)
class Family:
    """One intervention family."""

    name: str
    # the conditions swept by its preset (+experiment=<name>), `none` included where it is compared
    conditions: tuple[str, ...]
    # (primary, reference) pairs of the analysis: a metric is + when the primary does better
    comparisons: tuple[tuple[str, str], ...]
    # default targets of a source checkpoint: `others` (the source run's other behaviours) or `all` of them
    targets: str

    @property
    def interventions(self) -> tuple[str, ...]:
        """The family's interventions (`<family>_self`, `<family>_task`), `none` left out."""
        return tuple(c for c in self.conditions if c != NONE)


# lesion's primary is task-lesion, as in the authors' notebooks, so + means lesioning the self hurt more
FAMILIES = {
    f.name: f
    for f in (
        Family(
            name="freeze",
            conditions=("freeze_self", "freeze_task"),
            comparisons=(("freeze_self", "freeze_task"),),
            targets="others",
        ),
        Family(
            name="lesion",
            conditions=("lesion_self", "lesion_task", NONE),
            comparisons=(("lesion_task", "lesion_self"), (NONE, "lesion_self"), (NONE, "lesion_task")),
            targets="all",
        ),
    )
}
# every intervention a transfer can apply, `none` first
INTERVENTIONS = (NONE, *(i for f in FAMILIES.values() for i in f.interventions))
# (family, primary, reference) of every comparison, in the analysis' order
COMPARISONS = tuple((f.name, p, r) for f in FAMILIES.values() for p, r in f.comparisons)

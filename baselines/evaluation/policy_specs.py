"""The policies of an evaluation grid: ``--policies`` names parsed into :class:`PolicySpec`
(``random``, ``consensus[:PLANNER]``, ``consensus-bare``, ``pinning``, ``predictor``, ``models``,
a model folder or an SB3 ``.zip``; the grammar is in ``baselines/evaluation/evaluate.py``) and
every learned spec repeated once per planner (:func:`with_learned_planners`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from baselines.learning.sb3_policy import find_models, sb3_label

__all__ = ["ALL_PLANNERS", "PolicySpec", "resolve_policies", "with_learned_planners"]

#: Planners an evaluation can name (``consensus:P``, ``--learned-planners``, planner mode).
ALL_PLANNERS = ("exact", "iaco", "iaco-2opt", "aco", "pso", "greedy", "fixed")


@dataclass(frozen=True)
class PolicySpec:
    """A policy of the grid: ``kind`` is "random", "consensus", "consensus-bare" or "sb3"."""

    label: str
    kind: str
    planner: str | None = None
    path: Path | None = None
    scenario: str | None = None  # sb3: the scenario it was trained on


def _sb3_spec(path: Path) -> PolicySpec:
    label, scenario = sb3_label(path)
    return PolicySpec(label, "sb3", path=path, scenario=scenario)


def resolve_policies(specs: Sequence[str], scenarios: Sequence[str],
                     models_dir: Path = Path("models")) -> tuple[list[PolicySpec], list[str]]:
    """Parse policy names (see the module docstring) into specs; returns (specs, notes)."""
    out: list[PolicySpec] = []
    notes: list[str] = []
    for s in specs:
        if s == "random":
            out.append(PolicySpec("random", "random"))
        elif s.partition(":")[0] in ("consensus", "scripted", "consensus-bare", "pinning", "predictor"):
            head, _, planner = s.partition(":")
            kind = "consensus" if head == "scripted" else head
            out.append(PolicySpec(s, kind, planner=planner or None))
        elif s == "models":
            for sc in scenarios:
                runs = find_models(models_dir / sc)
                ckpts = sorted((models_dir / sc).glob("checkpoints/step_*"), key=lambda p: p.name)
                if not runs:
                    notes.append(f"no SB3 models found in {models_dir / sc}/: skipped" + (
                        f" (training in progress? latest checkpoint {ckpts[-1]}: pass it to "
                        "--policies to evaluate it)" if ckpts else ""))
                out += [_sb3_spec(r) for r in runs]
        elif s.endswith(".zip") and Path(s).is_file():
            out.append(_sb3_spec(Path(s)))
        else:
            runs = find_models(Path(s))
            if not runs:
                raise ValueError(f"policy {s!r}: not random, consensus[:planner], pinning[:planner], "
                                 "predictor[:planner], "
                                 "models, an SB3 .zip, or a directory holding baselines.learning.train model "
                                 "folders "
                                 "(model.json + config.json, or legacy model.zip + config.json)")
            out += [_sb3_spec(r) for r in runs]
    for spec in out:
        if spec.kind == "sb3" and spec.scenario is not None and spec.scenario not in scenarios:
            notes.append(f"{spec.label} was trained on {spec.scenario}, not in the grid: skipped")
    return out, notes


def with_learned_planners(specs: Sequence[PolicySpec], planners: Sequence[str]) -> list[PolicySpec]:
    """Every learned (SB3) spec once per planner of ``planners`` (labelled ``"<label> [P]"``;
    the planner assigns the slots the learned agent is then scored against, as for
    ``consensus:P``); other specs unchanged. No planners: ``specs`` as given."""
    if not planners:
        return list(specs)
    out: list[PolicySpec] = []
    for spec in specs:
        if spec.kind != "sb3":
            out.append(spec)
            continue
        for planner in planners:
            if planner not in ALL_PLANNERS:
                raise ValueError(f"learned_planners: {planner!r} is not a planner; expected one of "
                                 f"{', '.join(ALL_PLANNERS)}")
            out.append(PolicySpec(f"{spec.label} [{planner}]", "sb3", planner=planner, path=spec.path,
                                  scenario=spec.scenario))
    return out

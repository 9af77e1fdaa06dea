"""Grouping: which contenders are runs of one learner (trained with different seeds), and their groups.

Two learned contenders are runs of one learner when the group keys of their
:class:`~cable_comanip_env.tools.contenders.RunInfo` agree (training settings equal but for the
seed, same checkpoint): :func:`group_contenders` finds them before any episode runs,
:func:`make_groups` turns the evaluated runs into
:class:`~cable_comanip_env.tools.comparison_results.ContenderGroup` rows with their labels.
"""

from __future__ import annotations

from collections import Counter
from typing import Dict, List, Optional, Sequence, Union

from cable_comanip_env.tools.comparison_results import ContenderGroup, ContenderResult
from cable_comanip_env.tools.contenders import Contender
from cable_comanip_env.tools.formatting import short

__all__ = ["group_contenders", "make_groups"]


def group_contenders(contenders: Sequence[Union[Contender, ContenderResult]]) -> List[List[int]]:
    """Indices of the contenders that are runs of one learner, one list per learner with >= 2 runs.

    Two contenders are runs of one learner when both have a
    :class:`~cable_comanip_env.tools.contenders.RunInfo` with equal ``group_key`` (training
    settings equal but for the seed, same checkpoint). Groups come in the order of their first
    member; a run alone is no group.

    Raises:
        ValueError: two runs of one learner with the same training seed (the same directory
            twice, or a copy): a seed interval needs independent runs.
    """
    by_key: Dict[str, List[int]] = {}
    for index, contender in enumerate(contenders):
        if contender.run is not None:
            by_key.setdefault(contender.run.group_key, []).append(index)
    groups = [indices for indices in by_key.values() if len(indices) > 1]
    for indices in groups:
        seen: Dict[Optional[int], str] = {}
        for index in indices:
            info, label = contenders[index].run, contenders[index].label
            assert info is not None
            if info.training_seed in seen:
                raise ValueError(f"{short(seen[info.training_seed])} and {short(label)} are runs of {info.name} with "
                                 f"the same training seed {info.training_seed}: the interval across seeds needs "
                                 f"independent runs (give each run once, or do not group: --no-group)")
            seen[info.training_seed] = label
    return groups


def _group_labels(groups: Sequence[List[ContenderResult]]) -> List[str]:
    """``<algo> <learner>`` per group, with the first member's label added where two groups share one."""
    names = [members[0].run.name if members[0].run is not None else members[0].label for members in groups]
    counts = Counter(names)
    return [name if counts[name] == 1 else f"{name} [{members[0].label}]" for name, members in zip(names, groups)]


def make_groups(results: Sequence[ContenderResult], indices: Sequence[Sequence[int]],
                confidence: float) -> List[ContenderGroup]:
    """The :class:`~cable_comanip_env.tools.comparison_results.ContenderGroup` of each list of
    indices into `results` (as :func:`group_contenders` gives them), labelled ``<algo> <learner>``.

    Args:
        results: the evaluated contenders, in contender order.
        indices: one list of indices per group.
        confidence: confidence level of the groups' intervals, in (0, 1).
    """
    members = [[results[i] for i in group] for group in indices]
    return [ContenderGroup(label, group_members, confidence)
            for label, group_members in zip(_group_labels(members), members)]

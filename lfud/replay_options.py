"""The options of replay (``conf/replay/*.yaml``, :class:`lfud.replay.Replayer`): which keys there are and the
rule each value must meet, checked before anything is learned or replayed.

:meth:`lfud.replay.Replayer.arguments_from_config` turns the keys of a ``conf/replay`` node into the
replayer's constructor arguments with these checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lfud.errors import ConfigError, check_rules

#: Keys accepted in ``policy_settings``.
POLICY_SETTINGS = ("dt", "time_scale")
#: Keys of ``conf/replay/*.yaml`` that describe the evaluation protocol (which configurations, in how
#: many worker processes), not the replayer.
PROTOCOL_KEYS = ("num_configs", "config_seed", "n_jobs")
#: Keyword arguments of :class:`lfud.replay.Replayer` that a ``conf/replay`` node may set.
REPLAYER_ARGUMENTS = ("translation_only", "max_gap_duration", "velocity_limit_scale", "settle_time", "ik_restarts", "seed", "demo_attempts",
                      "hold_failed_goals")


#: the rule each checked :class:`lfud.replay.Replayer` argument must meet, and how it is said
ARGUMENT_RULES = {
    "max_gap_duration": (lambda v: v >= 0, "must be >= 0 s"),
    "velocity_limit_scale": (lambda v: 0 < v <= 1, "must be in (0, 1]"),
    "settle_time": (lambda v: v >= 0, "must be >= 0 s"),
    "ik_restarts": (lambda v: int(v) == v and v >= 0, "must be an integer >= 0"),
    "demo_attempts": (lambda v: int(v) == v and v >= 1, "must be an integer >= 1"),
    "seed": (lambda v: int(v) == v and v >= 0, "must be an integer >= 0"),
}


def is_positive_number(value: Any) -> bool:
    """``value`` is a number (or a string of one) > 0."""
    try:
        return float(value) > 0
    except (TypeError, ValueError):
        return False


def check_replayer_arguments(policy_settings: Mapping[str, Any], **arguments: Any) -> None:
    """Check :class:`lfud.replay.Replayer` settings: ``policy_settings`` and those ``arguments`` that :data:`ARGUMENT_RULES` has a rule for.

    Raises:
        ValueError: naming the setting, its allowed range and the value given.
    """
    unknown = set(policy_settings) - set(POLICY_SETTINGS)
    if unknown:
        raise ConfigError(f"unknown policy_settings {sorted(unknown)}; expected some of {POLICY_SETTINGS}")
    for key in POLICY_SETTINGS:
        if key in policy_settings and not (policy_settings[key] is None or is_positive_number(policy_settings[key])):
            raise ConfigError(f"policy_settings[{key!r}] must be > 0, got {policy_settings[key]!r}")
    check_rules(ARGUMENT_RULES, **arguments)


def check_num_configs(num_configs: Any) -> int:
    """``num_configs`` as an int; a ValueError unless it is a whole number >= 0 (``1.5``, ``-3`` and ``"x"`` are refused)."""
    try:
        whole = int(num_configs) == num_configs and not isinstance(num_configs, bool)
    except (TypeError, ValueError):
        whole = False
    if not whole or num_configs < 0:
        raise ConfigError(f"num_configs must be an integer >= 0, got {num_configs!r}")
    return int(num_configs)

"""Skill-policy plugins (``conf/policy/``): see :class:`lfud.policy.Policy`."""

from lfud.plugins.policies.dmp import DMPPolicy

__all__ = ["DMPPolicy"]

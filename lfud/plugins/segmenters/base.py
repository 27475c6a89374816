"""What the sampled segmenters (AR-HMM, BP-AR-HMM) share: their options' rules, one check, one settings type.

scikit-learn's pattern (``BaseEstimator``, ``_parameter_constraints``):

* the constructor only stores its arguments (:meth:`SegmenterBase._store`), so Hydra's
  ``instantiate``, :func:`lfud.errors.check_option_types` and :func:`lfud.plugins.class_config`
  read every option, its type and its default from the one explicit signature;
* :attr:`SegmenterBase.constraints` maps an option to its rule, written once (the options both
  segmenters take are ruled here, a subclass adds its own); :meth:`SegmenterBase.check_params`
  checks every option the table names, then the rules that tie options together;
* ``cls.Settings``, a frozen dataclass made from the constructor's signature (same names, types
  and defaults), is what one chain is given: :meth:`SegmenterBase.settings` returns it, checked.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from lfud.errors import Rule, check_rules
from lfud.plugins.segmenters.ar_emissions import JUNCTION_PAIRS, SIGMA_SHRINKAGES

#: the rules of :func:`lfud.plugins.segmenters.chains.select_chain` (``chain_selection``)
#: (the last two pick from kept samples, :func:`~lfud.plugins.segmenters.chains.kept_sweeps`)
CHAIN_SELECTIONS = ("log_likelihood", "log_joint", "min_expected_hamming", "aligned_majority")


def is_number(value: Any) -> bool:
    """A real number, not a bool (``True > 0`` would pass a comparison) nor a string."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


class SegmenterBase:
    """Base of the sampled segmenters: the constructor stores the options, :meth:`check_params` checks
    them against :attr:`constraints`, :meth:`settings` hands them to a chain as ``cls.Settings``."""

    #: option -> rule, for the options every sampled segmenter takes; a subclass extends it
    constraints: ClassVar[dict[str, Rule]] = {
        "num_chains": (lambda v: v >= 1, "must be >= 1"),
        "num_iterations": (lambda v: v >= 1, "must be >= 1"),
        "n_jobs": (lambda v: v >= 1, "must be >= 1"),
        "ar_order": (lambda v: v >= 1, "must be >= 1"),
        "dof_offset": (lambda v: v > 1, "must be > 1 so that E[Sigma] exists"),
        "sigma_scale": (lambda v: v > 0, "must be > 0"),
        "precision_scale": (lambda v: v > 0, "must be > 0"),
        "chain_selection": (lambda v: v in CHAIN_SELECTIONS, f"must be one of {CHAIN_SELECTIONS}"),
        "junction_pairs": (lambda v: v in JUNCTION_PAIRS, f"must be one of {JUNCTION_PAIRS}"),
        "sigma_shrinkage": (lambda v: v in SIGMA_SHRINKAGES, f"must be one of {SIGMA_SHRINKAGES}"),
        "selection_burn_in": (lambda v: 0.0 <= v < 1.0, "must be in [0, 1)"),
        "selection_samples_per_chain": (lambda v: v >= 1, "must be >= 1"),
    }
    #: the frozen dataclass of the constructor's arguments, made for each subclass (:meth:`__init_subclass__`)
    Settings: ClassVar[type]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "__init__" in vars(cls):
            cls.Settings = _settings_type(cls)

    def _store(self, arguments: Mapping[str, Any]) -> None:
        """Store the constructor's arguments (call as ``self._store(locals())``), nothing else: checks
        wait for :meth:`check_params`, so a config can be built, inspected and swept before it is used."""
        for name in inspect.signature(type(self)).parameters:
            setattr(self, name, arguments[name])

    def check_params(self) -> None:
        """Raise a ConfigError naming the first bad option; needs no data (the apps call it before loading any)."""
        check_rules(self.constraints, **{name: getattr(self, name) for name in self.constraints})
        self._check_together()

    def _check_together(self) -> None:
        """The rules that tie several options together (none here; a subclass may add some)."""

    def settings(self) -> Any:
        """Every option, checked, as ``type(self).Settings``; a number is given its annotated type
        (``int`` / ``float`` / ``bool``: a Hydra override ``kappa=30`` is an int)."""
        self.check_params()
        values = {}
        for f in dataclasses.fields(self.Settings):
            value = getattr(self, f.name)
            values[f.name] = f.type(value) if f.type in (int, float, bool) and value is not None else value
        return self.Settings(**values)


def _settings_type(cls: type) -> type:
    """A frozen dataclass with ``cls``'s constructor arguments as fields (their annotations, their
    defaults), reachable (and so picklable, for the chains' worker processes) as ``cls.Settings``."""
    hints = typing.get_type_hints(cls.__init__)
    fields = [(name, hints.get(name, Any), dataclasses.field(default=param.default))
              for name, param in inspect.signature(cls).parameters.items()]
    settings = dataclasses.make_dataclass("Settings", fields, frozen=True, module=cls.__module__)
    settings.__qualname__ = f"{cls.__qualname__}.Settings"
    settings.__doc__ = f"The options of :class:`{cls.__qualname__}` as one chain gets them (see its docstring)."
    return settings

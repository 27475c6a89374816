"""Segmenter plugins: the beta-process AR-HMM (:class:`BPARHMM`) and the fixed-K AR-HMM (:class:`ARHMM`).

Both share the VAR(r) emission code in :mod:`lfud.plugins.segmenters.ar_emissions`, so comparing
them isolates the beta-process feature prior.
"""

from lfud.plugins.segmenters.arhmm import ARHMM
from lfud.plugins.segmenters.bparhmm import BPARHMM

__all__ = ["ARHMM", "BPARHMM"]

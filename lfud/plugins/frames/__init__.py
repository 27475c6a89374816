"""Frame-inference plugins (``conf/frames/``): see :class:`lfud.frames.FrameInferer`."""

from lfud.plugins.frames.endpoint_cluster import EndpointCluster, EndpointClusterFrames
from lfud.plugins.frames.endpoint_variance import EndpointVarianceFrames

__all__ = ["EndpointCluster", "EndpointClusterFrames", "EndpointVarianceFrames"]

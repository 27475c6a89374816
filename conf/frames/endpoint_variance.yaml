# Per label, the frame in which the segment endpoints have the lowest RMS spread.
_target_: lfud.plugins.frames.endpoint_variance.EndpointVarianceFrames
max_spread: 0.05           # m; above this no frame explains the label (unassigned)
orientation_weight: 0.0    # m per rad of orientation spread; 0 = positions only
min_segments: 2            # fewer endpoints than this: no spread, unassigned

# Niekum's rule: per label, cluster segment endpoints in every candidate frame (objects + torso).
_target_: lfud.plugins.frames.endpoint_cluster.EndpointClusterFrames
distance_threshold: 0.05   # m, single-linkage link distance between endpoints
orientation_weight: 0.0    # m per rad of endpoint rotation; 0 = positions only (the paper)
min_cluster_size: 2        # clusters smaller than this (singletons) are discarded
arrangement_tolerance: 0.01  # m; a cluster must span >= 2 object arrangements (same-arrangement demos agree in every frame)
pool_unclustered: true      # a segment no cluster of its label explains takes the frame where most other arrangements end near it (any label)

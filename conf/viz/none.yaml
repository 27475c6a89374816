# No visual debugging: every logging call does nothing and rerun is never imported.
_target_: lfud.viz.NullVisualizer

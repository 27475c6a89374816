# ArUco tags seen by the head RGB-D camera, poses refined on the depth image
# (lfud/plugins/perception/aruco.py). Object poses are tag poses (e.g. lfud/plugins/tasks/whiteboard_survey/task.py).
_target_: lfud.plugins.perception.aruco.ArucoPerception
tags: ???                  # the task's tag table, filled in by the app (task.tags): object -> {id: ArUco id, size: black square's side, m}
dictionary: DICT_4X4_50
corner_refinement: SUBPIX  # NONE | SUBPIX | CONTOUR | APRILTAG (tools/results/perception.md compares them)
detector_parameters:       # cv2.aruco.DetectorParameters fields to change (the rest: OpenCV's defaults)
  # (sic, OpenCV's spelling) default 0.3; 0.5 halves the in-plane rotation error with SUBPIX.
  # The threshold windows stay at OpenCV's 3..23 px: without the 3 px one (~1.3 ms faster) a
  # grazing holder tag was missed in 1 of 200 frames at OpenCV's default bit margin (with the
  # margin below both found all 200: tools/results/perception.md). Robustness first.
  relativeCornerRefinmentWinSize: 0.5
  # default 0.13: read each bit from the middle 40 % of its cell; the holder's tag is seen
  # ~65° off its normal (bits ~2 px tall) and was missed in 4 of 600 frames with 0.13, 2 with 0.3
  # (seeds 0-299, noisy and perfect frames).
  perspectiveRemoveIgnoredMarginPerCell: 0.3
refine_with_depth: true    # false: PnP poses only (method aruco_pnp)
mask_shrink: 0.9           # depth pixels inside the detected quad scaled by this about its centre
outlier_sigma: 2.5         # plane-fit outlier threshold, robust standard deviations
max_refits: 5              # outlier-rejection refits of the plane at most
min_depth_points: 30       # fewer valid depth pixels / inliers: keep the PnP pose

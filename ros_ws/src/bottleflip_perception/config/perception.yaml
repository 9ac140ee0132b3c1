# Perception tunables (m, rad unless stated). Loaded by
# bottleflip_perception.cap_detector.load_detector_params; the scenario YAML
# (bottleflip_sim/config) gives the camera and the bottle geometry.
detector:
  min_valid_fraction: 0.2     # fewer valid depth pixels -> bad image
  max_fit_points: 1000        # object points used by the fine fit (random subset)
  coarse_fit_points: 250      # points per hypothesis in the coarse fits
  coarse_iterations: 12
  fine_iterations: 30
  min_sigma_m: 0.0005         # floor of the per-point depth noise used as weight
  model_error_m: 0.0003       # added to the cap covariance (shape/tessellation mismatch), per axis
  min_inlier_fraction: 0.7    # of the fit residuals within 3 robust scales
  max_rms_m: 0.004            # weighted rms residual of a bottle-shaped object
  min_cap_points: 8           # fewer cap points -> cap hidden (not visible)
  min_cap_points_out_of_view: 40  # cap top centre outside the image: enough cap points to trust the fit
  cap_point_band_m: 0.003
  early_accept_inlier_fraction: 0.97  # a coarse fit this good skips the other hypotheses
  early_accept_rms_m: 0.0015
  refine_cap: true            # final translation-only fit of the cap cylinder
  cap_refine_max_shift_m: 0.005
  cap_fit_dilation: true      # the cap fit also estimates a uniform surface offset (apparent size)
  cap_fit_along_rays: true    # cap residuals along the pixel rays (else closest-point distance)
  cap_fit_max_points: 800     # random subset of the cap points for the refit (speed)
  cap_prior_model_error_m: 0.002  # sd added to the bottle-fit prior of the cap refit (shape mismatch)
  cap_dilation_prior_m: 0.002
  seed: 0
segmentation:
  plane_bin_m: 0.004          # height histogram bin for the support planes
  plane_min_points: 400       # inliers in the full image
  plane_search_points: 8000   # points the plane search looks at (speed)
  plane_max_tilt_rad: 0.26
  plane_max_count: 3
  plane_min_extent_m: 0.08    # narrower horizontal patches (a cap top) are not planes
  plane_inlier_base_m: 0.002  # + 3 sigma(z)
  min_height_m: 0.006         # object points stand this far above their plane
  max_height_m: 0.30
  min_object_points: 60
  max_object_extent_m: 0.25
  max_candidates: 3           # clusters the detector tries (largest first)
  max_neighbour_gap_m: 0.02   # 3-D gap between neighbouring pixels that cuts a cluster

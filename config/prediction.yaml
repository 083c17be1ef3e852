# Zone map and warning thresholds (plain YAML; the ROS node takes the same names as parameters,
# see gear_modal_ros/monitor/settings.py).
zones:
  harmonics: 10            # n of the Hill problem
  zone_step_rad_s: 2.0     # sweep step of the zone map
  zone_k_max: 3            # parametric harmonics 1..k_max
  nf_warn: 1.0             # parametric zone: NF_(j,k) < nf_warn
  zone_k_forced: 3         # forced mesh orders 1..k_forced
  zone_forced_band: 0.02   # |k Omega - w| <= band * w
  # zone_min_rad_s / zone_max_rad_s: 0 (default) takes the model's operating_range_rad_s
prediction:
  nf_error: 0.3            # ERROR inside a parametric zone below this NF
  horizon_s: 30.0          # WARN when a zone is predicted to be entered within this time
  stale_s: 2.0             # STALE without a valid speed sample for this long
  clear_s: 2.0             # a lower level only after it held this long
  alarm_deadband_rad_s: 2.0   # WARN band around a zone: max(this, alarm_deadband_frac Omega)
  alarm_deadband_frac: 0.01
  nf_hysteresis: 1.25
  margin_warn: 0.5         # WARN inside a principal parametric region with less margin than this
  window_s: 5.0            # speed-trend window
  trend_pairs: all         # Theil-Sen over every pair (disjoint: Theil's i, i + m/2 pairs)
  # Below ~500 rad/s the 3216 Hz mode is strongly frequency-modulated (NF << 1, n-dependent,
  # paper observations 4-5): monitor the power-producing range only.
  monitored_min_rad_s: 500.0
  monitored_max_rad_s: 1500.0

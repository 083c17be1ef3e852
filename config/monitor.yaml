# Parameters of the gear_modal_monitor node (ros__parameters format). Also read by
# `gear-modal replay --params`. Units are in the names; see `gear_modal_ros/monitor/settings.py`.
# "/**": every node that reads this file, in any namespace (-r __ns:=/t1, the launch file's
# namespace:=t1, one per turbine); a section keyed "gear_modal_monitor" would apply only to
# /gear_modal_monitor, and the node refuses to start on a file without a section for it.
/**:
  ros__parameters:
    model_file: ""                      # empty: the embedded paper case (config/paper_case.yaml)
    harmonics: 10
    # speed sources: the first is the primary; the others are cross-checked against it
    speed_topics: ["/rotor_speed", "/generator/joint_states"]
    speed_types: ["std_msgs/msg/Float64", "sensor_msgs/msg/JointState"]
    speed_units: ["rpm", "rad/s"]
    speed_ratios: [1.0, 0.23157894736842105]   # wheel-shaft speed per measured speed (22/95)
    speed_joint_names: ["", "pinion_shaft"]
    max_mesh_frequency_rad_s: 2500.0    # physical maximum (overspeed); above: a glitch
    max_accel_rad_s2: 500.0             # faster mesh-frequency changes between samples: glitches
    allow_reversal: false
    disagreement_tolerance: 0.02
    # load: with a model that has stiffness tables at several torques (e.g.
    # config/paper_gear_data.yaml) the mesh stiffness and zone map follow a torque topic
    torque_topic: ""                    # empty: the model's design torque
    torque_type: "std_msgs/msg/Float64"
    torque_ratio: 1.0                   # pinion torque [N m] per measured torque
    torque_rebuild_fraction: 0.1        # rebuild when the load moved by more than 10 %
    nf_warn: 1.0
    nf_error: 0.3
    horizon_s: 30.0
    stale_s: 2.0
    clear_s: 2.0
    alarm_deadband_rad_s: 2.0
    alarm_deadband_frac: 0.01
    window_s: 5.0
    trend_pairs: all                   # Theil-Sen over every pair (disjoint: Theil's pairs)
    evaluate_period_s: 0.01            # evaluate states at most at 100 Hz of sample time
    basis_period_s: 0.1                # recompute the basis at most at 10 Hz
    omega_deadband_rad_s: 2.0
    monitored_min_rad_s: 500.0          # below: the 3216 Hz mode is frequency-modulated
    monitored_max_rad_s: 1500.0
    zone_min_rad_s: 0.0                 # 0: the model's operating range
    zone_max_rad_s: 0.0
    zone_step_rad_s: 2.0
    zone_k_max: 3
    zone_cache_dir: ""
    output_dir: "out/monitor"
    mcap_enabled: true
    mcap_max_bytes: 268435456
    mcap_chunk_bytes: 32768
    rerun_enabled: true
    rerun_rotate_s: 3600.0             # new .rrd part every hour of log time (viewer merges)
    rerun_connect: ""
    hardware_id: "wind-turbine-gearbox/intermediate-stage"
    diagnostics_period_s: 1.0

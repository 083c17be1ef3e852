# Parameters of the gear_modal_monitor node for the whole GRC 750 kW drivetrain
# (config/grc750_drivetrain.yaml: planetary, intermediate and high-speed stages), monitored
# from one rotor-speed topic. Also read by `gear-modal replay --params`.
# Every Omega below is the planetary (first) stage's mesh frequency, 99 x the rotor speed;
# each stage is analysed at its own multiple of it (intermediate 4.733 x, high-speed
# 18.109 x), and zones, warnings and diagnostics name their stage.
# "/**": every node that reads this file, in any namespace (-r __ns:=/t1, the launch file's
# namespace:=t1, one per turbine); a section keyed "gear_modal_monitor" would apply only to
# /gear_modal_monitor, and the node refuses to start on a file without a section for it.
/**:
  ros__parameters:
    model_file: "grc750_drivetrain.yaml"  # a bare name: the shipped model
    harmonics: 10
    speed_topics: ["/rotor_speed"]
    speed_types: ["std_msgs/msg/Float64"]
    speed_units: ["rpm"]
    speed_ratios: [1.0]                 # rotor speed per measured speed
    speed_joint_names: [""]
    max_mesh_frequency_rad_s: 400.0     # rotor 4.0 rad/s (38 rpm): above, a glitch
    max_accel_rad_s2: 100.0
    allow_reversal: false
    disagreement_tolerance: 0.02
    torque_topic: ""
    nf_warn: 1.0
    nf_error: 0.3
    horizon_s: 30.0
    stale_s: 2.0
    clear_s: 2.0
    alarm_deadband_rad_s: 0.5           # 0.5 % of Omega at rated (229 rad/s)
    alarm_deadband_frac: 0.005
    window_s: 5.0
    trend_pairs: all
    evaluate_period_s: 0.01
    basis_period_s: 0.1
    omega_deadband_rad_s: 0.5
    # the two-frequency (lattice) basis of the adjacent parallel stages beside the per-stage
    # ones: ~/cross_stage_nf and nf/cross/<pair> in the recording (no zones from it yet)
    cross_stage_pairs: ["intermediate:high_speed"]
    lattice_harmonics: 3
    monitored_min_rad_s: 49.5           # the rotor's operating range 0.5..2.6 rad/s
    monitored_max_rad_s: 257.4
    zone_min_rad_s: 0.0                 # 0: the model's operating range
    zone_max_rad_s: 0.0
    zone_step_rad_s: 2.0                # per stage scaled with its Omega_s
    zone_k_max: 3
    zone_cache_dir: ""
    output_dir: "out/monitor"
    mcap_enabled: true
    mcap_max_bytes: 268435456
    mcap_chunk_bytes: 32768
    rerun_enabled: true
    rerun_rotate_s: 3600.0
    rerun_connect: ""
    hardware_id: "wind-turbine-gearbox/grc750-drivetrain"
    diagnostics_period_s: 1.0

"""gear_modal_ros: parametric-resonance monitor for gear stages.

Periodic time-variant modal analysis after Pedersen, Santos & Hede (2010): basis eigenvalues,
normalization factors (NF) and their continuation over the mesh frequency Omega, a zone map
of parametric and forced resonances, and a monitor that predicts them from shaft speeds.

Layers, each importing only those below it (``test/test_architecture.py`` keeps the rules)::

    app      command line, figures, validation
    ros      rclpy node, messages, replay (the only rclpy importer)
    io       bags, zone cache, settings files, Rerun recording
    monitor  settings, trend, zones, prediction, session (no files, no ROS)
    model    model dataclasses, YAML loader, generators
    gears    mesh-stiffness forms, gear geometry, ISO 6336, potential energy
    core     periodic system, Hill, basis, NF, continuation, corrector
    errors, units

Every module, by layer (a test fails when one is missing here)::

    app/cli               the gear-modal command line
    app/fleet             fleet reanalysis on Ray: every bag of every turbine
    app/plots             report figures (the paper's Figs. 2, 7-10)
    app/screenshots       the recording in the real Rerun viewer
    app/validation        the paper's results recomputed
    ros/demo_bag          synthetic turbine runs as bags (demo, fleet)
    ros/messages          ROS messages of the outputs, speed decoding
    ros/node              the gear_modal_monitor lifecycle node
    ros/outputs           outputs shared by the node and the replay
    ros/replay            a bag replayed through the monitoring session
    ros/republish         a bag's speeds published at the recorded rate
    ros/status            gear-modal status: a terminal view of a node
    ros/transitions       the lifecycle services, transitions on a thread
    io/bag/               rosbag2 bags (MCAP and sqlite3): write and read
    io/bag/db3            sqlite3 (.db3) storage files
    io/bag/files          opening regular files only
    io/bag/listing        a bag directory's members and metadata.yaml
    io/bag/mcap_scan      one MCAP file's bytes, with damage recovery
    io/bag/reader         read_bag, recover_bag
    io/bag/schema         message definitions, type hashes, QoS profiles
    io/bag/writer         the MCAP bag writer and metadata.yaml
    io/builds             a session's builds: model file and zone map
    io/fleet_store        fleet files, keys and the result store
    io/params             settings files (ros__parameters, plain YAML)
    io/progress           progress bars
    io/rerun/             the Rerun recording
    io/rerun/blueprint    the viewer layout
    io/rerun/campbell     Campbell diagram geometry, mesh orders, zone bands
    io/rerun/events       level lanes and text logs
    io/rerun/logger       RerunLogger, the session's recording
    io/rerun/parts        .rrd parts: rotation, finishing, the CLI
    io/rerun/series       NF, thresholds and speed series
    io/rerun/shapes       mode shapes
    io/rerun/style        colours and names
    io/rerun/tables       zone tables
    io/resources          packaged models and configs
    io/sink_thread        a writer thread with a bounded queue
    io/sweep_files        speed sweeps as files
    io/zone_cache         the zone-map cache on disk
    monitor/cross_zones   cross-stage zones of a drivetrain
    monitor/decision      the predictor's state machine (compiled)
    monitor/exposure      a run's exposure to the zones (fleet tables)
    monitor/levels        the levels OK, WARN, ERROR, STALE
    monitor/prediction    margins, time to entry, graded states
    monitor/regions       instability zones and principal regions
    monitor/session       the monitoring session of node and replay
    monitor/settings      every setting, defined once
    monitor/sources       speed sources and their mesh frequency
    monitor/trend         the speed trend (Theil-Sen, disjoint pairs)
    monitor/zone_data     Zone and ZoneMap
    monitor/zone_sweep    what the zone extractors share
    monitor/zones         the zone map over the operating range
    model/checks          numerical checks of a built model
    model/fields          field-by-field reading with bounded messages
    model/files           a model's files: where they may lie, reading
    model/gear_model      GearModel: inertias, shafts, meshes, damping
    model/generators      scalable test models
    model/loader          model files validated into a GearModel
    model/planetary       planetary stages in a model file
    model/rigid           rigid couplings
    model/tables          stiffness table files
    model/yaml_limits     a size-, alias- and depth-limited YAML reader
    gears/gear_stiffness  a gear pair's mesh stiffness from gear data
    gears/geometry        spur gear pair geometry
    gears/helical         helical pairs: transverse section, slices
    gears/iso6336         ISO 6336-1 method B stiffness
    gears/potential_energy  mesh stiffness by the potential-energy method
    gears/stiffness       mesh-stiffness forms and their Fourier coefficients
    core/basis            basis eigenvalues (Section 2.3)
    core/continuation     Taylor-sorted continuation (Eq. 20)
    core/corrector        the compiled corrector
    core/floquet          Floquet multipliers from the monodromy
    core/hill             Hill's hyper-matrix (Eq. 8-9)
    core/incremental      the incremental basis update
    core/lattice          the two-frequency basis of a stage pair
    core/nf               normalization factors (Eq. 23)
    core/quasiperiodic    Hill's method with two base frequencies
    core/quasistatic      quasi-static eigenfrequencies (Eq. 22)
    core/response         modal forced and free response (Eq. 15-19)
    core/stability        noise floors, Floquet growth, damping margins
    core/stages           per-stage analysis of a drivetrain
    core/system           the periodic system (Eq. 1) and its reduction
    errors                the exception hierarchy
    units                 unit conversions

The names below are the public API; they load on first use, so ``import gear_modal_ros`` is
cheap and needs no ROS installation.
"""
from importlib import import_module

__version__ = '0.1.0'

_EXPORTS = {
    'core': ['PeriodicSystem', 'ElasticReduction', 'HillSpectrum', 'harmonic_indices',
             'hyper_matrix', 'solve_dense', 'ModeReferences', 'BasisSolution', 'solve_basis',
             'select_basis', 'normalization_factors', 'ContinuationTracker', 'SweepResult',
             'Veering', 'StructuredHill', 'monodromy', 'multipliers', 'forced_response',
             'free_response', 'modal_response', 'integrate', 'quasi_static_frequencies'],
    'gears': ['GearData', 'GearPair', 'PairGeometry', 'pair_geometry', 'MeshStiffness',
              'RectangularStiffness', 'TabulatedStiffness', 'FourierStiffness',
              'LoadDependentStiffness', 'IsoStiffness', 'iso_stiffness', 'MeshStiffnessCurve',
              'mesh_stiffness_curve', 'GearStiffnessReport', 'gear_mesh_stiffness'],
    'model': ['Gear', 'Mesh', 'Shaft', 'GearModel', 'load_model', 'model_from_dict',
              'torsional_chain', 'warm_up'],
    'monitor': ['Level', 'Setting', 'MonitorSettings', 'ZoneSettings', 'PredictionSettings',
                'InputSettings', 'SessionSettings', 'OutputSettings', 'SpeedSource',
                'SpeedTrend', 'Trend', 'Zone', 'ZoneMap', 'build_zone_map',
                'ResonancePredictor', 'WarningRecord', 'MonitorSession', 'MonitorPipeline',
                'MonitorBuild', 'PipelineStep', 'StateChange', 'InlineBuilds',
                'BackgroundBuilds'],
    'io': ['BagWriter', 'BagContents', 'BagMessage', 'read_bag', 'recover_bag',
           'build_monitor', 'load_params_file', 'load_settings', 'default_model_path',
           'write_sweep', 'zone_map_for', 'load_zone_map', 'save_zone_map'],
    'errors': ['GearModalError', 'SystemMatrixError', 'GearDataError', 'ModelError',
               'SettingsError', 'BagError', 'ReplayError'],
    'units': ['TWO_PI', 'RPM_PER_RAD_S', 'RAD_S_PER_RPM', 'SPEED_UNITS', 'speed_to_rad_s',
              'rpm_per_mesh_rad_s', 'hz_from_rad_s'],
}
_WHERE = {name: sub for sub, names in _EXPORTS.items() for name in names}
__all__ = ['__version__'] + [n for names in _EXPORTS.values() for n in names]


def __getattr__(name):
    # PEP 562: load the subpackage that defines a public name on first access
    sub = _WHERE.get(name)
    if sub is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(import_module(f'{__name__}.{sub}'), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

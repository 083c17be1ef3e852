"""Builds for a monitoring session: the model from its file and its zone map from the cache.

:func:`build_monitor` is the session's ``build`` strategy (see
:class:`gear_modal_ros.monitor.session.MonitorSession`); it reads files, so it lives here and
not in the monitor layer.
"""
from __future__ import annotations

from ..model.loader import load_model
from ..monitor.session import MonitorBuild
from ..monitor.settings import MonitorSettings
from .resources import resolve_model_path
from .zone_cache import zone_map_for

__all__ = ['build_monitor', 'confined_build', 'allowed_model_dirs']


def allowed_model_dirs(settings: MonitorSettings) -> list[str] | None:
    """The directories a model file set at run time, and every file it names, must lie in
    (``model_dirs``), or None when they are not set."""
    return [d for d in settings.session.model_dirs if d] or None


def confined_build(settings: MonitorSettings, model=None, torque_N_m: float | None = None,
                   progress=False) -> MonitorBuild:
    """:func:`build_monitor` for a run-time change: a model file loaded again is confined
    to ``model_dirs`` with every file it names (the live node's rebuilds)."""
    return build_monitor(settings, model, torque_N_m, progress, confined=True)


def build_monitor(settings: MonitorSettings, model=None, torque_N_m: float | None = None,
                  progress=False, confined: bool = False) -> MonitorBuild:
    """The model (from ``model_file`` unless given), at ``torque_N_m`` if given, and its zone
    map for ``settings`` (from the zone cache when the key matches).

    Parameters
    ----------
    settings : MonitorSettings
    model : GearModel or None
        Start from this model instead of loading ``model_file``.
    torque_N_m : float or None
        Evaluate the load-dependent stiffness at this pinion torque [N m].
    progress : bool or callable
        True: a progress bar while a zone map is built; or ``progress(iterable, desc)``.
    confined : bool
        Load ``model_file`` confined to ``model_dirs`` (when set) with every file it names.

    Returns
    -------
    MonitorBuild

    Raises
    ------
    ModelError, SettingsError
        A bad model file, or settings that do not fit the model (no zone range).
    """
    if model is None:
        dirs = allowed_model_dirs(settings) if confined else None
        model = load_model(resolve_model_path(settings.session.model_file), allowed_dirs=dirs)
    if torque_N_m is not None:
        model = model.with_torque(torque_N_m)
    zmap, _ = zone_map_for(model, settings.zones, settings.session.zone_cache_dir or None,
                           progress=progress)
    return MonitorBuild(model, zmap, settings, torque_N_m)

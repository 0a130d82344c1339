"""Plots of a recorded run (matplotlib, Agg): joint velocities, path, clearance, tracking."""

import os
from typing import Any

from dmp_generator import mcap_reader
from hqp_dmp.recorded_run import joint_velocities, load_run, Run
from hqp_dmp.run_metrics import tracking_errors, VELOCITY_LIMITS
import numpy as np

#: The stacks' collision-avoidance safety distance (config/stacks/*.yaml), m.
SAFETY_DISTANCE = 0.02


def _ellipsoid_mesh(obstacle: Any, n: int = 16) -> tuple[np.ndarray, ...]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    points = (unit * obstacle.semi_axes) @ np.asarray(obstacle.rotation).T + obstacle.center
    return points[..., 0], points[..., 1], points[..., 2]


def _equal_axes(axis: Any, points: np.ndarray) -> None:
    # Metres look like metres: obstacles keep their shape and distances compare by eye.
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, max(float(np.max(high - low)) / 2, 1e-3)
    axis.set_xlim(centre[0] - half, centre[0] + half)
    axis.set_ylim(centre[1] - half, centre[1] + half)
    axis.set_zlim(centre[2] - half, centre[2] + half)
    axis.set_box_aspect((1, 1, 1))


def _scenario_name(run: Run) -> str:
    """Return the scenario of a recording: its run metadata, else the file's (or bag's) name."""
    named = mcap_reader.metadata(run.path).get('hqp_dmp', {}).get('scenario')
    if named:
        return named
    stem = os.path.splitext(os.path.basename(run.path))[0]
    return stem[:-2] if stem.endswith('_0') else stem


def plot_title(run: Run) -> str:
    """Return ``<scenario> — <file>`` (and a warning for an incomplete file)."""
    title = f'{_scenario_name(run)} — {os.path.basename(run.path)}'
    if run.coverage is not None and not run.coverage.complete:
        title += f' (INCOMPLETE: ends at t = {run.coverage.duration_s:.2f} s)'
    return title


def _velocity_figure(plt: Any, run: Run, qd: np.ndarray, limits: tuple[float, ...],
                     title: str) -> Any:
    figure, axes = plt.subplots(len(run.joint_names), 1, sharex=True, figsize=(12, 11))
    for i, axis in enumerate(axes):
        axis.plot(run.joint_t, qd[:, i], lw=1.0, color='tab:blue', label='q̇ (/joint_states)')
        peak = float(np.max(np.abs(qd[:, i]))) if len(qd) else 0.0
        # Scaled to the motion: a limit far outside it would flatten the curve to a line.
        span = max(1.15 * peak, 1e-3)
        axis.set_ylim(-span, span)
        limit = limits[i]
        label = f'±limit {limit:.3g} rad/s'
        if limit <= span:
            axis.axhline(limit, color='r', ls='--', lw=0.8, label=label)
            axis.axhline(-limit, color='r', ls='--', lw=0.8)
        else:
            # Off scale: drawn at the edge, with its value, so that it is still visible.
            axis.axhline(span, color='r', ls=':', lw=1.2,
                         label=f'{label} (off scale: peak {peak / limit:.0%} of it)')
            axis.axhline(-span, color='r', ls=':', lw=1.2)
        axis.set_ylabel(f'q̇{i + 1} [rad/s]')
        axis.set_title(run.joint_names[i], fontsize=8, loc='left')
        axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel('t [s]')
    figure.suptitle(f'Joint velocities: {title}', fontsize=10)
    figure.tight_layout()
    return figure


def _path_figure(plt: Any, run: Run, title: str) -> Any:
    from matplotlib.lines import Line2D
    figure = plt.figure(figsize=(9, 6.5))
    axis = figure.add_subplot(projection='3d')
    if len(run.ee):
        axis.plot(*run.ee.T, color='tab:blue', label='end effector (/hqp/end_effector)')
    if len(run.target):
        axis.plot(*run.target.T, color='tab:orange', ls='--', label='DMP target (/dmp/target)')
    if run.goal is not None:
        axis.scatter(*run.goal, marker='*', s=80, color='k', label='goal (last /goal)')
    extent = [run.ee, run.target] + ([run.goal[None]] if run.goal is not None else [])
    for obstacle in run.obstacles:
        mesh = _ellipsoid_mesh(obstacle)
        axis.plot_wireframe(*mesh, color='r', lw=0.4, alpha=0.6)
        extent.append(np.stack([m.ravel() for m in mesh], axis=1))
    handles, labels = axis.get_legend_handles_labels()
    if run.obstacles:
        handles.append(Line2D([], [], color='r', lw=0.8))
        labels.append(f'obstacle{"s" if len(run.obstacles) > 1 else ""} at the end (/obstacles)')
    _equal_axes(axis, np.concatenate([e.reshape(-1, 3) for e in extent]))
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_zlabel('z [m]')
    axis.set_title(f'End-effector path: {title}', fontsize=10)
    # Outside the axes: inside, the legend hides part of the path.
    figure.legend(handles, labels, loc='center left', bbox_to_anchor=(0.68, 0.5), fontsize=8)
    figure.subplots_adjust(left=0.0, right=0.7)
    return figure


def _clearance_figure(plt: Any, run: Run, safety_distance: float, title: str) -> Any:
    figure, axis = plt.subplots(figsize=(12, 3.8))
    axis.plot(run.clearance_t, run.clearance, lw=1.0, color='tab:blue',
              label='clearance, robot to obstacles (/sim/clearance, MuJoCo ground truth)')
    axis.axhspan(0.0, safety_distance, color='orange', alpha=0.25,
                 label=f'safety distance {safety_distance:g} m (collision-avoidance task)')
    axis.axhline(0.0, color='r', lw=0.8, label='contact')
    k = int(np.argmin(run.clearance))
    axis.plot(run.clearance_t[k], run.clearance[k], 'v', color='k', label='minimum')
    axis.annotate(f'min {run.clearance[k]:.3f} m at t = {run.clearance_t[k]:.2f} s',
                  (run.clearance_t[k], run.clearance[k]), textcoords='offset points',
                  xytext=(10, 12), fontsize=8)
    top = float(np.max(run.clearance[np.isfinite(run.clearance)], initial=safety_distance))
    axis.set_ylim(min(0.0, float(run.clearance[k])) - 0.02, max(top, safety_distance) * 1.1)
    axis.set_xlabel('t [s]')
    axis.set_ylabel('clearance [m]')
    axis.set_title(f'Clearance: {title}', fontsize=10)
    # Outside the axes, so that it hides no data.
    axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def _tracking_figure(plt: Any, t: np.ndarray, errors: np.ndarray, title: str) -> Any:
    figure, axis = plt.subplots(figsize=(12, 3.5))
    axis.plot(t, errors * 1000.0, lw=1.0, color='tab:blue',
              label='|end effector − DMP target| (interpolated at each feedback)')
    rms = float(np.sqrt(np.mean(errors ** 2)))
    axis.axhline(rms * 1000.0, color='tab:green', ls='--', lw=0.8,
                 label=f'RMS {rms * 1000.0:.2f} mm (tracking_rms_m)')
    axis.set_xlabel('t [s]')
    axis.set_ylabel('tracking error [mm]')
    axis.set_ylim(0.0, max(float(np.max(errors)) * 1000.0 * 1.15, 1e-3))
    axis.set_title(f'Tracking error: {title}', fontsize=10)
    # Outside the axes, so that it hides no data.
    axis.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return figure


def make_plots(path: str | Run, out_dir: str,
               velocity_limits: tuple[float, ...] = VELOCITY_LIMITS,
               safety_distance: float = SAFETY_DISTANCE) -> list[str]:
    """Write the PNG plots of a run; plots without data are not written.

    ``joint_velocities.png``, ``end_effector_path.png``, ``clearance.png`` and
    ``tracking_error.png``, each titled with the scenario and the file.

    Args:
        path: A recording (file or bag folder), or a :class:`Run` already loaded.
        out_dir: Where the PNGs go (created).
        velocity_limits: (n,) rad/s, drawn as the ±limit lines.
        safety_distance: m, shaded on the clearance plot.

    Returns:
        The paths written.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    run = path if isinstance(path, Run) else load_run(path)
    os.makedirs(out_dir, exist_ok=True)
    title = plot_title(run)
    figures = []
    qd = joint_velocities(run)
    if len(qd):
        figures.append(('joint_velocities.png',
                        _velocity_figure(plt, run, qd, velocity_limits, title)))
    if len(run.ee) or len(run.target):
        figures.append(('end_effector_path.png', _path_figure(plt, run, title)))
    if len(run.clearance):
        figures.append(('clearance.png', _clearance_figure(plt, run, safety_distance, title)))
    t, errors = tracking_errors(run)
    if len(t):
        figures.append(('tracking_error.png', _tracking_figure(plt, t, errors, title)))
    written = []
    for name, figure in figures:
        written.append(os.path.join(out_dir, name))
        figure.savefig(written[-1], dpi=100)
        plt.close(figure)
    return written

"""Figures (matplotlib, Agg backend, PNG): one module and one function per figure.

- :func:`plot_tensor_points` (:mod:`.tensor_points`): a tensor frame in BEV with the points of
  percentile, CA-CFAR and P3DP side by side, and the ground-truth boxes;
- :func:`plot_power_density` (:mod:`.power_density`): P3DP's DoG power density over a scene;
- :func:`plot_point_density` (:mod:`.point_density`): aligned points by normalised KDE density
  (MF-KDE) beside DoppDrive's kept points;
- :func:`plot_accuracy_fps` (:mod:`.accuracy_fps`): BEV AP versus FPS of an experiment's rows,
  with ENS and the rtx3090 / cpu-here budget lines;
- :func:`write_experiment_figures` / :func:`write_figures` (:mod:`.experiment`): all of them
  into one folder (``edgeradar experiment --figures DIR``, ``edgeradar figures``).

Each plotting function takes plain data and a path, returns the PNG's path, and fills an
optional ``record`` dict with what it drew (:func:`._canvas.record_axes`).
"""

from .accuracy_fps import plot_accuracy_fps
from .experiment import FIGURE_FILES, read_result, write_experiment_figures, write_figures
from .point_density import plot_point_density
from .power_density import plot_power_density
from .scenes import simulated_point_scene, simulated_tensor_scene
from .tensor_points import plot_tensor_points

__all__ = ["FIGURE_FILES", "plot_accuracy_fps", "plot_point_density", "plot_power_density", "plot_tensor_points",
           "read_result", "simulated_point_scene", "simulated_tensor_scene", "write_experiment_figures",
           "write_figures"]

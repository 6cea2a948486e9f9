"""Top-down image of a robot episode: arena, obstacles, path, goal, robot (``rgb_array``).

Drawn with matplotlib's Agg canvas (no display, no pyplot state): the task's square arena
``[-boundary, boundary]^2`` in the task frame, the world's obstacles (cylinders as discs,
boxes as rotated rectangles), the path driven this episode (a line), the waypoint (a cross
inside its goal-tolerance square) and the robot (its footprint disc and a heading stick).
"""
import math
from typing import Sequence, Tuple

import numpy as np
from turtlebot_sim.worlds import Obstacle

#: Image side [px] of :func:`top_down_image`.
IMAGE_SIZE = 256


def top_down_image(boundary: float, obstacles: Sequence[Obstacle], path: np.ndarray,
                   waypoint: Tuple[float, float], goal_tolerance: float,
                   pose: Tuple[float, float, float], robot_radius: float,
                   size: int = IMAGE_SIZE) -> np.ndarray:
    """Return an ``(size, size, 3)`` uint8 image (see the module docstring)."""
    # lazy: matplotlib only for rendering (the training and node paths never draw)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # lazy: as above
    from matplotlib.patches import Circle, Rectangle  # lazy: as above

    dpi = 64
    figure = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(figure)
    axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
    margin = 0.1 * boundary
    axes.set_xlim(-boundary - margin, boundary + margin)
    axes.set_ylim(-boundary - margin, boundary + margin)
    axes.set_aspect('equal')
    axes.axis('off')
    axes.add_patch(Rectangle((-boundary, -boundary), 2 * boundary, 2 * boundary,
                             fill=False, edgecolor='0.5', linewidth=1.0))
    for obstacle in obstacles:
        x, y = obstacle.position
        if obstacle.kind == 'cylinder':
            axes.add_patch(Circle((x, y), obstacle.radius, color='0.25'))
        else:
            sx, sy = obstacle.size[0], obstacle.size[1]
            c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
            corner = (x - (c * sx - s * sy) / 2, y - (s * sx + c * sy) / 2)
            axes.add_patch(Rectangle(corner, sx, sy, angle=math.degrees(obstacle.yaw),
                                     color='0.25'))
    if len(path) > 1:
        axes.plot(path[:, 0], path[:, 1], color='tab:blue', linewidth=1.5)
    gx, gy = waypoint
    axes.add_patch(Rectangle((gx - goal_tolerance, gy - goal_tolerance), 2 * goal_tolerance,
                             2 * goal_tolerance, fill=False, edgecolor='tab:green'))
    axes.plot([gx], [gy], marker='x', color='tab:green', markersize=8, markeredgewidth=2)
    x, y, yaw = pose
    axes.add_patch(Circle((x, y), robot_radius, color='tab:orange'))
    axes.plot([x, x + 2 * robot_radius * math.cos(yaw)],
              [y, y + 2 * robot_radius * math.sin(yaw)], color='black', linewidth=2)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()

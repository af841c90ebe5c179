"""The README's figure of issue 12: the paper's arm threading between three circles along a
planned path (obstacle_paths.plan_path), with the clearance along the swept motion.

Run from the repository root with the package installed (extra plot):
``python docs/img/make_obstacle_path.py`` (``--n4``: also the four-segment arm past two
circles, docs/img/obstacle_path_n4.png, planned over the sampled layers of plan_path's n >= 4
method).
"""

import sys

import numpy as np

from dualtriangle import kinematics, obstacles, pipeline, presets
from dualtriangle.constraints import Constraints
from dualtriangle.obstacle_paths import path_figure, plan_path

arm = presets.paper_arm()
q0 = np.array(presets.Q0)
scene = [
    obstacles.Circle(np.array([2.8, -3.0]), 0.33),
    obstacles.Circle(np.array([2.55, 2.25]), 0.2),
    obstacles.Circle(np.array([4.75, -2.85]), 0.25),
]
targets = pipeline.line_path([5.9, -0.1], [5.0, -2.0], 8)
cons = Constraints.make(arm, obstacles=scene, clearance=0.02)
path = plan_path(arm, targets, np.zeros(2), q0, "min-norm", cons)
print(path.status, path.cost, path.greedy_cost, path.min_distance)
path_figure(path, arm, scene, "docs/img/obstacle_path.png", clearance=0.02)

if "--n4" in sys.argv[1:]:
    # the scene of tests/test_obstacle_paths.py's n = 4 tests: the per-waypoint chain cuts
    # the first circle between waypoints, the plan does not
    arm4 = presets.paper_arm(4)
    q04 = np.array([0.5, -0.3, -0.4, -0.3])
    scene4 = [obstacles.Circle(np.array([6.5, -2.25]), 0.25)]
    scene4.append(obstacles.Circle(np.array([7.75, -0.25]), 0.25))
    targets4 = pipeline.line_path(kinematics.endpoint(arm4, q04), [5.0, -2.5], 6)[1:]
    cons4 = Constraints.make(arm4, obstacles=scene4, clearance=0.02)
    path4 = plan_path(arm4, targets4, np.zeros(2), q04, "min-norm", cons4)
    print(path4.status, path4.cost, path4.greedy_cost, path4.min_distance)
    path_figure(path4, arm4, scene4, "docs/img/obstacle_path_n4.png", clearance=0.02)

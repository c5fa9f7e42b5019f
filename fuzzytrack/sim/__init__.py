"""Closed-loop simulation of the ball-following robot (plant, camera, scenarios, metrics)."""

from fuzzytrack.sim.camera import BallProjection, CameraParams, GeometricSensor, make_camera, project_ball
from fuzzytrack.sim.plant import DriveParams, make_plant
from fuzzytrack.sim.run import SimConfig, SimRun, make_closed_loop, simulate
from fuzzytrack.sim.scenarios import Scenario, ScenarioError, load_scenarios

__all__ = [
    "BallProjection",
    "CameraParams",
    "DriveParams",
    "GeometricSensor",
    "Scenario",
    "ScenarioError",
    "SimConfig",
    "SimRun",
    "load_scenarios",
    "make_camera",
    "make_closed_loop",
    "make_plant",
    "project_ball",
    "simulate",
]

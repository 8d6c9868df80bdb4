"""Recorded grasps: read a log (:mod:`~safegrasp.identify.logs`), identify the friction coefficient and the
CoM offset with the exact limit set (:mod:`~safegrasp.identify.friction`,
:mod:`~safegrasp.identify.identification`), and replay the log's ``N(t)`` in the simulator."""
from .identification import Identification, identify_log, replay
from .logs import GraspLog, load_log, log_from_simulation, write_log

__all__ = ["GraspLog", "load_log", "write_log", "log_from_simulation", "Identification", "identify_log", "replay"]

"""Exports of a semcov run for robotics tooling.

`python -m semcov.export mcap RUN_DIR [--out mission.mcap]` writes the run in RUN_DIR (the output
directory of `python -m semcov.run`: plan.json and, for closed-loop runs, wire_log.csv) as ROS 2
messages (CDR) in an MCAP file that Foxglove, `ros2 bag` (Jazzy, MCAP storage) and any MCAP reader
with a ROS 2 decoder open. Topics, frames, units and time base: `semcov.export.ros2`; the message
definitions: `semcov/export/msg/SOURCES.md`; the layout of the default closed-loop world:
`docs/foxglove/semcov_mission.json`.

`python -m semcov.export nav2 RUN_DIR [--out DIR]` writes each robot's occupancy (free where the
plan admits it) as Nav2 map_server files `<robot>.yaml` + `<robot>.pgm`: `semcov.export.occupancy`.
The MCAP's clock and poses: `semcov.export.timeline`; robot models and frames:
`semcov.export.robot_model`; the Foxglove layout written beside the MCAP: `semcov.export.foxglove`.

`python -m semcov.export replay RUN_DIR [--out replay.html]` writes a grounded run as one
self-contained 3D replay page (Drake's Meshcat: the scene mesh, each robot moving along its grounded
trajectory, refused and undecided cells marked): `semcov.export.replay`.
"""

from semcov.export.mcap_io import export_run, write_mcap
from semcov.export.replay import write_replay
from semcov.export.ros2 import Record, run_records

__all__ = ["Record", "export_run", "run_records", "write_mcap", "write_replay"]

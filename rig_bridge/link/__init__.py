"""The CAN link to the rig: the DBC frames (``rig.dbc``, ``rig_fd.dbc``) and their codec, the
bus (python-can) and its options, the setpoint stream, and the rig controller's side of the
protocol (setpoint buffer, playback, commands). Imports nothing of rig_bridge but its core."""

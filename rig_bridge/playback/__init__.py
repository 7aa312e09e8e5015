"""Protocol playback: the bridge's control loop (stream a schedule to the rig, the twin in
lockstep, the safety checks, the MCAP log)."""

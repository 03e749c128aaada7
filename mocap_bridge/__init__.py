"""Qualisys motion capture (qtm-rt) -> ``<ns>/mocap/<body>`` poses.

* `mocap_bridge.qtm_frames`: QTM 6DOF body -> world `Pose` (mm -> m, column-major rotation
  matrix -> yaw, QTM frame -> world frame), 6D settings XML, ``--map`` resolution (pure).
* `mocap_bridge.stream_stats`: frame rate, stalls and tracking dropouts (pure).
* `mocap_bridge.backoff`: reconnection delays (pure).
* `mocap_bridge.node`: ``ltl-fleet mocap-qualisys``, the asyncio/Zenoh shell.
"""

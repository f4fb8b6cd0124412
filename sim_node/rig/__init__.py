"""The ROS 2 rig: plant node, SIL orchestration, fault relay, parent watch, hostile-input fuzzing."""

"""The simulated world: omni kinematics integration, humans, collisions, command watchdog;
its node publishes mocap poses and the clock like the lab would."""

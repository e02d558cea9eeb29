"""The real G1 and the tools around it (docs/real-robot.md): Unitree's DDS messages and their CRC, RealG1 with
its wire process, the safety supervisor, the bring-up, the simulator served as a DDS robot, the head cameras, the
web viewer."""

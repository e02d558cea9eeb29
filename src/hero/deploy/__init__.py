"""The real G1 over Unitree's DDS interface (docs/real-robot.md): the messages and their CRC, RealG1 with its wire
process, the safety supervisor, the bring-up, the simulator served as a DDS robot, the head cameras."""

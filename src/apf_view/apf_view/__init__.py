"""Live view of the robot: a Foxglove WebSocket bridge and a web page of our own."""

# Parameters of the real robot (robot.launch.yaml). Values that differ from each node's defaults.
/**:
  ros__parameters: {}

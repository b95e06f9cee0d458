# Parameters of the simulated robot (sim.launch.yaml). Values that differ from each node's defaults.
/**:
  ros__parameters: {}

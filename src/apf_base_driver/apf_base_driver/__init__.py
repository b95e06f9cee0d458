"""Four-stepper base: kinematics, framed serial protocol, driver node, mock MCU."""

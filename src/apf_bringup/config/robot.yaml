# Parameters of the real robot (robot.launch.yaml), on top of each package's config/ defaults.
# Keys are /**/<node> so they also apply under a namespace (namespace:=robot1).
/**/planner_node:
  ros__parameters:
    camera_x_m: 0.16          # camera at the robot's front, as in apf_vision/config/detector.yaml
/**/driver_node:
  ros__parameters:
    cmd_timeout_s: 0.3        # a dead planner (6 missed 20 Hz commands) stops the motors < 0.5 s

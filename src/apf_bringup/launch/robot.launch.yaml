# The real robot: USB camera, detector, APF planner, and the base driver on the microcontroller's
# serial port.
#   ros2 launch apf_bringup robot.launch.yaml port:=/dev/ttyACM0 method:=robust
#   python -m apf_bringup.launch robot port:=/dev/ttyACM0                      (here)
launch:
- arg: {name: port, default: /dev/ttyACM0, description: Serial port of the microcontroller}
- arg: {name: method, default: robust,
        description: 'APF force model: khatib, krogh, sfeir, sun_gauss, sun, robust'}
- arg: {name: namespace, default: '', description: ROS namespace of every node (e.g. robot1)}
- arg: {name: params_file, default: $(find-pkg-share apf_bringup)/config/robot.yaml,
        description: Parameters of all nodes on the robot}

- node:
    pkg: apf_vision
    exec: camera_node
    name: camera
    namespace: $(var namespace)
    param:
    - {from: $(var params_file)}
- node:
    pkg: apf_vision
    exec: detector_node
    name: detector
    namespace: $(var namespace)
    param:
    - {from: $(var params_file)}
- node:
    pkg: apf_planner_ros
    exec: planner_node
    name: planner
    namespace: $(var namespace)
    param:
    - {from: $(var params_file)}
    - {name: method, value: $(var method)}
- node:
    pkg: apf_base_driver
    exec: driver_node
    name: driver
    namespace: $(var namespace)
    param:
    - {from: $(var params_file)}
    - {name: port, value: $(var port)}

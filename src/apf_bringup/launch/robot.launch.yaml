# The real robot: USB camera, detector, APF planner, and the base driver on the microcontroller's
# serial port.
#   ros2 launch apf_bringup robot.launch.yaml port:=/dev/apf_base method:=robust
#   python -m apf_bringup.launch robot port:=/dev/ttyACM0                     (here)
launch:
- arg: {name: port, default: /dev/apf_base,
        description: 'Serial port of the microcontroller (udev symlink, see apf_base_driver)'}
- arg: {name: method, default: robust,
        description: 'APF force model: khatib, krogh, sfeir, sun_gauss, sun, robust'}
- arg: {name: boundary_world, default: '',
        description: "World file (apf_common format) whose arena and start pose bound the planner (issue 12); '' (default) = no boundary"}
- arg: {name: namespace, default: '', description: ROS namespace of every node (e.g. robot1)}
- arg: {name: params_file, default: $(find-pkg-share apf_bringup)/config/robot.yaml,
        description: Parameters of all nodes on the robot}
- arg: {name: container, default: 'false',
        description: 'true: detector, planner and driver in one process on one executor (robot_container), same topics and parameters'}
- arg: {name: view, default: 'false',
        description: 'true: also start view_node (Foxglove WebSocket + the live page)'}
- arg: {name: view_address, default: 127.0.0.1,
        description: 'Address the view binds to; 0.0.0.0 opens it to the network'}
- arg: {name: view_token, default: '',
        description: 'Token the page buttons need (required for them off loopback)'}
- arg: {name: view_port, default: '8080', description: TCP port of the live page}
- arg: {name: foxglove_port, default: '8765', description: TCP port of the Foxglove WebSocket}

- node:
    pkg: apf_vision
    exec: camera_node
    name: camera_node
    namespace: $(var namespace)
    param:
    - {from: $(find-pkg-share apf_vision)/config/camera.yaml}
    - {from: $(var params_file)}
# cmd_vel, odom, base/state are relative names: namespace:=robot1 moves them, no remaps.
- group:        # the robot-side nodes as separate processes (the default)
    unless: $(var container)
    children:
    - node:
        pkg: apf_vision
        exec: detector_node
        name: detector_node
        namespace: $(var namespace)
        param:
        - {from: $(find-pkg-share apf_vision)/config/detector.yaml}
        - {from: $(var params_file)}
    - node:
        pkg: apf_planner_ros
        exec: planner_node
        name: planner_node
        namespace: $(var namespace)
        param:
        - {from: $(find-pkg-share apf_planner_ros)/config/planner.yaml}
        - {from: $(var params_file)}
        - {name: method, value: $(var method)}
        - {name: boundary_world_file, value: $(var boundary_world)}
    - node:
        pkg: apf_base_driver
        exec: driver_node
        name: driver_node
        namespace: $(var namespace)
        param:
        - {from: $(find-pkg-share apf_base_driver)/config/driver.yaml}
        - {from: $(var params_file)}
        - {name: port, value: $(var port)}
- node:         # container:=true: the same nodes, names, topics and parameters in one process
    pkg: apf_bringup
    exec: robot_container
    namespace: $(var namespace)
    if: $(var container)
    args: --nodes detector,planner,driver --param planner_node:method:=$(var method) --param planner_node:boundary_world_file:=$(var boundary_world) --param driver_node:port:=$(var port)
    param:
    - {from: $(find-pkg-share apf_vision)/config/detector.yaml}
    - {from: $(find-pkg-share apf_planner_ros)/config/planner.yaml}
    - {from: $(find-pkg-share apf_base_driver)/config/driver.yaml}
    - {from: $(var params_file)}
- node:
    pkg: apf_view
    exec: view_node
    name: view_node
    namespace: $(var namespace)
    if: $(var view)
    param:
    - {from: $(find-pkg-share apf_view)/config/view.yaml}
    - {name: address, value: $(var view_address)}
    - {name: token, value: $(var view_token)}
    - {name: page_port, value: $(var view_port)}
    - {name: foxglove_port, value: $(var foxglove_port)}

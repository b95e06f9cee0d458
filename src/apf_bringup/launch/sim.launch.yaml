# The whole robot in simulation: fake camera rendering a world file, detector, APF planner, and the
# base driver talking to the mock microcontroller over a pseudo-terminal (separate process, serial
# protocol v1 byte for byte, as on the robot).
#   ros2 launch apf_bringup sim.launch.yaml world:=$(ros2 pkg prefix apf_common)/share/apf_common/worlds/fig9.yaml method:=robust
#   python -m apf_bringup.launch sim world:=... method:=sun        (here, without ros2 launch)
launch:
- arg: {name: world, default: $(find-pkg-share apf_common)/worlds/fig10.yaml,
        description: World file (docs/CONTRACTS.md) the fake camera renders}
- arg: {name: method, default: robust,
        description: 'APF force model: khatib, krogh, sfeir, sun_gauss, sun, robust'}
- arg: {name: boundary_world, default: $(var world),
        description: "World file whose arena the planner keeps the robot inside (issue 12; '' = no boundary)"}
- arg: {name: namespace, default: '', description: ROS namespace of every node (e.g. robot1)}
- arg: {name: mcu_link, default: /tmp/apf_mock_mcu,
        description: Fixed path of the mock MCU's pty (a symlink the mock creates)}
- arg: {name: port, default: $(var mcu_link), description: Serial port the driver opens}
- arg: {name: mcu_corrupt_rate, default: '0.0',
        description: Probability per byte that the mock MCU flips a bit (both directions)}
- arg: {name: mcu_frame_log, default: /dev/null,
        description: File the mock MCU appends one JSON line per SET_RATES received to}
- arg: {name: params_file, default: $(find-pkg-share apf_bringup)/config/sim.yaml,
        description: Parameters of all nodes for the simulation}
- arg: {name: container, default: 'false',
        description: 'true: detector, planner and driver in one process on one executor (robot_container), same topics and parameters'}
- arg: {name: camera, default: 'true',
        description: 'false: no fake camera and detector (detections come from a bag, a test or a benchmark)'}
- arg: {name: driver_odom, default: odom,
        description: 'Topic the driver publishes its odometry on (a benchmark moves it away to hold the pose)'}
- arg: {name: view, default: 'false',
        description: 'true: also start view_node (Foxglove WebSocket + the live page)'}
- arg: {name: view_address, default: 127.0.0.1,
        description: 'Address the view binds to; 0.0.0.0 opens it to the network'}
- arg: {name: view_token, default: '',
        description: 'Token the page buttons need (required for them off loopback)'}
- arg: {name: view_port, default: '8080', description: TCP port of the live page}
- arg: {name: foxglove_port, default: '8765', description: TCP port of the Foxglove WebSocket}
- arg: {name: world_start_s, default: '0.0',
        description: 'ROS time [s] of world time 0 for moving objects (docs/CONTRACTS.md); 0 = the first /odom stamp'}

- executable:
    name: mock_mcu
    cmd: $(find-pkg-prefix apf_base_driver)/lib/apf_base_driver/mock_mcu --link $(var mcu_link) --corrupt-rate $(var mcu_corrupt_rate) --log-frames $(var mcu_frame_log)
- node:
    pkg: apf_vision
    exec: fake_camera_node
    name: fake_camera_node
    namespace: $(var namespace)
    if: $(var camera)
    param:
    - {from: $(find-pkg-share apf_vision)/config/fake_camera.yaml}
    - {from: $(var params_file)}
    - {name: world_file, value: $(var world)}
    - {name: world_start_s, value: $(var world_start_s)}
# cmd_vel, odom, base/state are relative names: namespace:=robot1 moves them, no remaps.
- group:        # the robot-side nodes as separate processes (the default)
    unless: $(var container)
    children:
    - node:
        pkg: apf_vision
        exec: detector_node
        name: detector_node
        namespace: $(var namespace)
        if: $(var camera)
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
        remap:
        - {from: odom, to: $(var driver_odom)}
- group:        # container:=true: the same nodes, names, topics and parameters in one process
    if: $(var container)
    children:
    - node:
        pkg: apf_bringup
        exec: robot_container
        namespace: $(var namespace)
        if: $(var camera)
        args: --nodes detector,planner,driver --param planner_node:method:=$(var method) --param planner_node:boundary_world_file:=$(var boundary_world) --param driver_node:port:=$(var port)
        ros_args: -r driver_node:odom:=$(var driver_odom)
        param:
        - {from: $(find-pkg-share apf_vision)/config/detector.yaml}
        - {from: $(find-pkg-share apf_planner_ros)/config/planner.yaml}
        - {from: $(find-pkg-share apf_base_driver)/config/driver.yaml}
        - {from: $(var params_file)}
    - node:
        pkg: apf_bringup
        exec: robot_container
        namespace: $(var namespace)
        unless: $(var camera)
        args: --nodes planner,driver --param planner_node:method:=$(var method) --param planner_node:boundary_world_file:=$(var boundary_world) --param driver_node:port:=$(var port)
        ros_args: -r driver_node:odom:=$(var driver_odom)
        param:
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

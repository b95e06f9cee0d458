# Replay a recorded run: the bag's camera images (and odometry) feed a fresh detector and planner;
# compare their /apf/status and /cmd_vel with the recorded ones. The planner's commands go to
# /replay/cmd_vel so they cannot reach a driver by accident.
#   ros2 launch apf_bringup replay.launch.yaml bag:=artifacts/demo/bag method:=sun
#   python -m apf_bringup.launch replay bag:=artifacts/demo/bag                   (here)
launch:
- arg: {name: bag, description: Bag directory (MCAP) written by python -m apf_bag record}
- arg: {name: method, default: robust,
        description: 'APF force model: khatib, krogh, sfeir, sun_gauss, sun, robust'}
- arg: {name: namespace, default: '', description: ROS namespace of every node (e.g. robot1)}
- arg: {name: params_file, default: $(find-pkg-share apf_bringup)/config/sim.yaml,
        description: Parameters of the detector and planner}

- executable:
    name: bag_play
    cmd: python3 -m apf_bag play $(var bag) --clock 100 --wait-for-subscribers 10 --delay 0.5 --topics /camera/image_raw /camera/camera_info /odom
- node:
    pkg: apf_vision
    exec: detector_node
    name: detector_node
    namespace: $(var namespace)
    param:
    - {from: $(find-pkg-share apf_vision)/config/detector.yaml}
    - {from: $(var params_file)}
    - {name: use_sim_time, value: true}
- node:
    pkg: apf_planner_ros
    exec: planner_node
    name: planner_node
    namespace: $(var namespace)
    param:
    - {from: $(find-pkg-share apf_planner_ros)/config/planner.yaml}
    - {from: $(var params_file)}
    - {name: method, value: $(var method)}
    - {name: use_sim_time, value: true}
    remap:
    - {from: cmd_vel, to: /replay/cmd_vel}

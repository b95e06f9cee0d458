# driver_node parameters for the real robot (CONTRACTS.md "Base"): mecanum, body 0.32 m × 0.36 m.
#
# Hardware these numbers assume (change them together if yours differs):
#   - 4 × NEMA 17 steppers, 200 full steps/rev (1.8°), direct drive (gear_ratio 1.0),
#   - A4988 / DRV8825 drivers at 1/8 microstepping → 1600 steps per wheel revolution,
#   - 80 mm mecanum wheels (wheel_radius_m 0.040 → 0.2513 m per revolution, 157 µm per step),
#   - wheel centres 0.24 m apart front-to-back and 0.32 m left-to-right (inside the 0.32 × 0.36 m
#     body; the wheels are ~40 mm wide).
# Speed: 0.3 m/s forward is 1910 steps/s per wheel; max_step_rate 4000 steps/s (2.5 rev/s, where a
# NEMA 17 still has ~60 % of its holding torque) gives a 0.63 m/s rim-speed ceiling, so 0.3 m/s plus
# a 1 rad/s turn (1 rad/s = 0.28 m/s of rim speed) fits without saturating. 4 motors × 4 kHz is
# 16 k step interrupts/s, comfortable for the firmware's timer ISR.
# Acceleration: 4000 steps/s² ≈ 0.63 m/s², 0 → 0.3 m/s in 0.48 s; gentle enough that a 3 kg base
# on rubber rollers does not skip steps or slip.
/**/driver_node:
  ros__parameters:
    port: /dev/apf_base            # udev symlink (README); "mock" = in-process simulator
    baud: 500000
    drive: mecanum                 # or "differential" (skid-steer, vy ignored)
    wheel_radius_m: 0.040
    wheel_separation_x_m: 0.24
    wheel_separation_y_m: 0.32
    steps_per_rev: 200
    microsteps: 8
    gear_ratio: 1.0
    max_step_rate: 4000.0          # [steps/s]
    max_step_accel: 4000.0         # [steps/s²] (the firmware enforces its own; HELLO reports it)
    # Microcontroller channel 0..3 → wheel; right-hand motors are mounted mirrored.
    wheel_order: [front_left, front_right, rear_left, rear_right]
    invert: [false, true, false, true]
    send_rate_hz: 25.0             # the loop: odom at 25 Hz (50 Hz costs ~3 points of a core, README)
    state_rate_hz: 10.0            # base/state (people, tests, the live view); at once on a start/stop
    cmd_timeout_s: 0.5
    odom_frame_id: odom
    base_frame_id: base_link

# umi3d up deploy [--sim SCENARIO] [--set policy.checkpoint=RUN/checkpoints/best]     umi3d graph check deploy
# The policy drives the arm from the wrist camera: camera -> policy -> robot -> arm -> camera. With --sim the
# camera renders from the arm twin's true wrist pose in the scenario's world (umi3d.sim.deploy), so the loop
# closes through the simulated rig; the referee starts the policy once the rig is up and scores the run
# (RUN/sim/deploy_report.json: reach / grasp / place).
description: run a trained policy on a CAN arm (STM32 clock, wrist camera, policy, robot, viewer)
rig: wrist
sim: {rig_calibration: "{sim_dir}/rig.yaml"}   # the scenario's true calibration (written by sim_setup)
sim_setup: umi3d.sim.setup:prepare_run
nodes:
  sync:
    service: sync
    sim: {port: "{sim_dir}/stm32"}
    real: {port: /dev/umi3d-stm32}
    compose: {devices: ["/dev/umi3d-stm32:/dev/umi3d-stm32"], group_add: [dialout]}
  camera:
    service: camera
    inputs: {trigger: sync/trigger, clock: sync/clock}
    # On the arm: every frame waits for the arm's truth to cover its exposure, then renders (at 1/8 size:
    # the policy sees 64x64), so a frame arrives one render after its exposure: up to 48 ms for the lock.
    # Two renderers side by side: on a loaded two-core host one render can take longer than a trigger period.
    sim:
      backend: twin
      max_frame_latency_ms: 48
      twin: {source: world, pose: arm, render_scale: 0.125, render_workers: 2}
    real: {backend: genicam}
    compose: {volumes: ["/dev/bus/usb:/dev/bus/usb"], device_cgroup_rules: ["c 189:* rmw"]}
  policy:
    service: policy
    inputs: {image: camera/image, state: robot/state}
    config: {checkpoint: runs/policy/checkpoints/best}   # `umi3d train D --out runs/policy` writes it
  robot:
    service: robot
    inputs: {actions: policy/actions, clock: sync/clock}
    # ARX L5 (UMI-3D's arm family): its 86 mm stroke covers the hand-held gripper's 85 mm, which the
    # Piper's 70 mm does not (chunks that open wider are refused). Action latency: 35 ms, measured on the
    # twin over SLCAN (`umi3d.sim.deploy.replay`: commanded vs true TCP). Speed limits: a hand moves up to
    # 1 m/s and 3 rad/s (the demonstrations' own); the joint-speed clip still guards the arm. The watchdog
    # must outlast a chunk period (8 steps of 50 ms) plus an inference, or it cuts every chunk short.
    # SCHED_FIFO (with root or CAP_SYS_NICE): the 200 Hz loop keeps its period on a loaded host.
    realtime: 50
    config: {arm: arx_l5, safety: {watchdog_s: 1.0},
             execution: {action_latency_s: 0.035, gripper_latency_s: 0.035, max_pos_speed_m_s: 1.0,
                         max_rot_speed_rad_s: 3.0}}
    # The twin's SLCAN over a Unix socket: a pty's bytes wait for a kernel worker, which the busy graph
    # starved for up to 149 ms (arm_lost); a socket delivers them in the writer's time.
    sim: {can: {interface: slcan, channel: "unix:{sim_dir}/robot-can.sock"}}
    real: {can: {interface: socketcan, channel: can0}}
    compose: {cap_add: [SYS_NICE]}
  viewer:
    service: viewer
    # Collection's LiDAR / LIO / recorder streams come from any node that has them (none here); the arm's
    # true TCP (sim) shows as tcp.
    inputs: {image: camera/image, clock: sync/clock, trigger: sync/trigger, cloud: "*/cloud", imu: "*/imu",
             map: "*/map", pose: "*/pose", camera_pose: "*/camera_pose", tcp_pose: "*/tcp_truth",
             events: "*/events"}
    config: {serve: false, save_rrd: "{run_dir}/live.rrd"}
    nice: 10
twins:
  # The rig clock runs 0.4 s ahead of the host's and 20 ppm slow: a stamp on the wrong clock breaks the loop.
  stm32: {module: services.sync.twin, args: [--rig-minus-host-ms, "400", --drift-ppm, "20"]}
  # The arm's own controller answers every command frame on time, as the motor firmware would.
  robot: {module: services.robot.twin, realtime: 50, args: [--arm, arx_l5, --socket, "{sim_dir}/robot-can.sock",
                                                            --truth-connect, "{router}", --rig, wrist]}
  # The person at the rig: starts the policy when the arm reports and frames flow, scores on stop.
  referee: {module: umi3d.sim.deploy.referee, args: [--router, "{router}", --rig, wrist]}

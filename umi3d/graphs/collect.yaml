# umi3d up collect [--sim SCENARIO]     umi3d graph check collect     umi3d graph mermaid collect
description: collect demonstrations with the wrist rig (STM32 clock, MID-360, fisheye camera, LIO, recorder, viewer)
rig: wrist
sim: {rig_calibration: "{sim_dir}/rig.yaml"}   # the scenario's true calibration (written by sim_setup)
sim_setup: umi3d.sim.setup:prepare_run
nodes:
  sync:
    service: sync
    sim: {port: "{sim_dir}/stm32"}
    real: {port: /dev/umi3d-stm32}
    compose: {devices: ["/dev/umi3d-stm32:/dev/umi3d-stm32"], group_add: [dialout]}
  lidar:
    service: lidar
    real: {lidar_ip: 192.168.1.110, host_ip: 192.168.1.50, allow_remote: true}
  camera:
    service: camera
    inputs: {trigger: sync/trigger, clock: sync/clock}
    # Two renderers side by side: one needs longer than a trigger period on a loaded two-core host, and
    # the camera twin then skips triggers (2026-12-15: 468 -> 709 of ~1 310 frames, dataset 233 -> 373).
    sim: {backend: twin, twin: {source: world, render_workers: 2}}
    real: {backend: genicam}
    compose: {volumes: ["/dev/bus/usb:/dev/bus/usb"], device_cgroup_rules: ["c 189:* rmw"]}
  lio:
    service: lio
    inputs: {cloud: lidar/cloud, imu: lidar/imu}
  recorder:
    service: recorder
    config: {root_dir: "{run_dir}/recordings", wait_for: [lidar/imu, lidar/cloud, camera/image]}
    sim: {linger_s: 120}   # twins on a busy machine may lag the wall clock; episodes wait for them
  viewer:
    service: viewer
    config: {serve: false, save_rrd: "{run_dir}/live.rrd"}
twins:
  stm32: {module: services.sync.twin}
  lidar: {module: services.lidar.twin, args: [--lidar-ip, 127.0.0.2, --host-ip, 127.0.0.1]}
  # The simulated person: starts/stops episodes on the scenario's script, ends the run when all are closed.
  operator: {module: umi3d.sim.operator, args: [--router, "{router}", --rig, wrist], ends_run: true}

# ROS 2 parameters of the harness executables (trip_player, validator, dashboard), in the same
# parameter-file form as roam_air.yaml: `trip_player --ros-args --params-file config/harness.yaml`.
# Each parameter is also a command-line option of the executable; a ROS parameter overrides it.
# The values here are the defaults. Units are in the names.
trip_player:
  ros__parameters:
    bag: ''                      # trip bag (.mcap or rosbag2 directory); or the BAG argument
    config: ['']                 # parameter files layered over config/roam_air.yaml ('' = none)
    rate: 0.0                    # x real time; 0: lockstep as fast as the graph (free-running: 1)
    free_running: false          # publish on the wall clock without waiting for the graph
    start_offset_s: 0.0          # start this far into the trip
    duration_s: 0.0              # play this long (0: to the end)
    loop: false                  # play the span again and again (stamps keep running on)
    start_paused: false          # resume with "resume" or "step" on /trip_player/control
    window: 5                    # lockstep: rider periods published ahead of the graph
    wait_for: controller,vehicle # roles whose subscriptions to wait for ("none": at once)
    wait_timeout_s: 60.0         # fail when they are not there after this long
    remap: ['']                  # topic remapping rules FROM:=TO ('' = none)
validator:
  ros__parameters:
    bag: ''                      # the trip being played: Wh/km over its smoothed GPS path
    config: ['']                 # parameter files layered over config/roam_air.yaml ('' = none)
    start_offset_s: 0.0          # the player's start_offset_s (with bag)
    record_every: 10             # score every N-th fast step of the predicted topics
dashboard:
  ros__parameters:
    port: 8765                   # WebSocket port (0: any free port)
    host: 127.0.0.1              # address to bind (this machine only)
    rate_hz: 50.0                # most messages per channel per second of sim time

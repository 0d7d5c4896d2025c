<?xml version="1.0"?>
<!-- The twin's node graph with a trip player, the validator and the Foxglove dashboard:

       ros2 launch dtwin_ros twin.launch.xml bag:=/path/to/trip.mcap

     The four twin nodes (battery, controller, motor, vehicle) step in lockstep on the player's
     inputs and run until stopped (n_steps 0, Ctrl-C). initial_soc and initial_speed_rpm come
     from the parameter file: set them to the trip's start (the trip player logs the state it
     starts from), or use `dtwin replay`, which does that for you. The validator publishes
     running scores on /validation/metrics; the dashboard serves ws://127.0.0.1:8765. -->
<launch>
  <arg name="bag" default="$(find-pkg-share dtwin_ros)/bags/trip1_flat_high_speed.mcap"
       description="trip bag to play (.mcap or rosbag2 directory)"/>
  <arg name="params_file" default="$(find-pkg-share dtwin_ros)/config/roam_air.yaml"
       description="the twin's parameter file (config/roam_air.yaml or your own)"/>
  <arg name="harness_file" default="$(find-pkg-share dtwin_ros)/config/harness.yaml"
       description="parameters of the trip player, the validator and the dashboard"/>
  <arg name="initial_soc" default="0.8" description="SoC at the first step, 0-1"/>
  <arg name="rate" default="0.0" description="player pace, x real time (0: as fast as the graph)"/>

  <node pkg="dtwin_ros" exec="battery" name="battery" output="screen">
    <param from="$(var params_file)"/>
    <param name="initial_soc" value="$(var initial_soc)"/>
    <param name="peers" value="battery,controller,motor,vehicle"/>
  </node>
  <node pkg="dtwin_ros" exec="controller" name="controller" output="screen">
    <param from="$(var params_file)"/>
    <param name="peers" value="battery,controller,motor,vehicle"/>
  </node>
  <node pkg="dtwin_ros" exec="motor" name="motor" output="screen">
    <param from="$(var params_file)"/>
    <param name="peers" value="battery,controller,motor,vehicle"/>
  </node>
  <node pkg="dtwin_ros" exec="vehicle" name="vehicle" output="screen">
    <param from="$(var params_file)"/>
    <param name="peers" value="battery,controller,motor,vehicle"/>
  </node>

  <node pkg="dtwin_ros" exec="trip_player" name="trip_player" output="screen">
    <param from="$(var harness_file)"/>
    <param name="bag" value="$(var bag)"/>
    <param name="rate" value="$(var rate)"/>
  </node>
  <node pkg="dtwin_ros" exec="validator" name="validator" output="screen">
    <param from="$(var harness_file)"/>
    <param name="bag" value="$(var bag)"/>
  </node>
  <node pkg="dtwin_ros" exec="dashboard" name="dashboard" output="screen">
    <param from="$(var harness_file)"/>
  </node>
</launch>

"""dtwin_ros: a digital twin of the Roam Air electric motorcycle powertrain as a ROS 2 graph."""

__version__ = '0.1.0'

"""The built-in simulator: a TIAGo-like robot with a sonar ring in a 2-D world.

It produces plain step data (echoes, poses, wheel angles); turning them into
ROS messages is the recorder's job, and it never touches the mapping engine.
"""

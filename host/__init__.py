"""Host side of the soft continuum robot control stack.

Sub-packages: ``host.learn`` (local polynomial kinematics, thesis ch. 2.2), ``host.data`` (data set
CSV files), ``host.model_file`` (the versioned model file read by every command).
"""

__version__ = "0.1.0"

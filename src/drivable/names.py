"""The names a user types and the defaults the command line shows, in a module that imports
nothing, so that ``drivable --help`` need not load the classifiers. Their owners take them
from here: :data:`drivable.classifiers.METHODS` (which refuses to differ),
:data:`drivable.config.PROFILES`, :data:`drivable.hardware.PLANS` and
:data:`drivable.hardware.ROBOT_SENSOR_HEIGHT`."""

# the thesis' methods in its order (3.4.1-3.4.3), then the fused default
METHOD_NAMES = ("variance", "pca", "depth", "fused")
DEFAULT_METHOD = "fused"

PROFILE_NAMES = ("tilting-laser", "lidar")

# the scan plans of drivable.hardware.scan_plan (thesis Figs. 4.1, 4.2; pan: a pan-tilt mount)
PLAN_NAMES = ("nod", "roll", "roll90", "pan")

# the roll joint's servo (drivable.hardware.ROLL_SERVOS): the thesis' (3475-4375 ticks,
# +-25.9 deg) or the wide one Fig. 4.2 right needs (the firmware's whole 1.0-2.5 ms, +-90 deg)
ROLL_SERVO_NAMES = ("thesis", "wide")

# ours: the simulated robot's laser centre above the floor, m (the thesis gives no height)
ROBOT_SENSOR_HEIGHT = 0.45

# the grid's cell, 10 x 10 cm (thesis 3.4.1): the classifier's and the maps' default, m
THESIS_CELL = 0.10

# the picture sets of drivable classify (all, the two drawn straight from arrays, none)
PICTURE_SETS = ("all", "fast", "none")

# the calibration protocols of drivable calibrate record (drivable.calibration.protocols):
# thesis, every PWM value (4.2); fit, ours, coarse steps both ways and a slow sweep
CALIBRATION_PROTOCOLS = ("thesis", "fit", "coarse", "repeatability")

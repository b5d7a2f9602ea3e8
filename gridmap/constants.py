"""Topic names, frame ids and ROS type names, in one place."""

TOPIC_TF_STATIC = "/tf_static"
LATCHED_TOPICS = frozenset({TOPIC_TF_STATIC})  # published once, to be kept for late subscribers
TOPIC_TF = "/tf"
TOPIC_SONAR = "/sonar_base"
TOPIC_GROUND_TRUTH = "/ground_truth_odom"
TOPIC_ODOM = "/mobile_base_controller/odom"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_MAP = "/map"  # what gridmap writes: the map and the path it was made with
TOPIC_PATH = "/path"

FRAME_ODOM = "odom"
FRAME_WORLD = "map"
FRAME_BASE = "base_footprint"
WHEEL_LEFT_JOINT = "wheel_left_joint"
WHEEL_RIGHT_JOINT = "wheel_right_joint"


def sonar_frame(index: int) -> str:
    """Frame id of the sonar with 0-based ``index`` (TIAGo numbering starts at 01)."""
    return f"base_sonar_{index + 1:02d}_link"


TYPE_RANGE = "sensor_msgs/msg/Range"
TYPE_ODOMETRY = "nav_msgs/msg/Odometry"
TYPE_TF = "tf2_msgs/msg/TFMessage"
TF_TYPES = (TYPE_TF, "tf/msg/tfMessage")  # ROS 2 and ROS 1
TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_LASER_SCAN = "sensor_msgs/msg/LaserScan"
TYPE_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TYPE_POSE_COVARIANCE = "geometry_msgs/msg/PoseWithCovarianceStamped"
TYPE_OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
TYPE_MAP_META = "nav_msgs/msg/MapMetaData"
TYPE_PATH = "nav_msgs/msg/Path"
POSE_TYPES = (TYPE_ODOMETRY, TYPE_POSE_COVARIANCE, TYPE_POSE_STAMPED)
# Names that mark a pose topic as the best poses there are: a simulator's truth,
# or the corrected poses of a dataset.
TRUTH_WORDS = ("ground_truth", "groundtruth", "ground-truth", "truth", "corrected")
BASE_FRAMES = (FRAME_BASE, "base_link")

METADATA_NAME = "gridmap"
WORLD_ATTACHMENT = "world.yaml"
WORLD_MEDIA_TYPE = "application/yaml"

POSE_SOURCES = ("ground-truth", "odom", "encoders")
POSE_TOPICS = {"ground-truth": TOPIC_GROUND_TRUTH, "odom": TOPIC_ODOM, "encoders": TOPIC_JOINT_STATES}

# TIAGo base, as in the course's base code.
WHEEL_RADIUS = 0.0985
WHEEL_SEPARATION = 0.4044

DEFAULT_RESOLUTION = 0.10  # metres per cell
# What a max-range reading (no echo) means to the map; the first is the default (README, "Max-range readings").
MAX_RANGE_MODES: tuple[str, ...] = ("skip", "use", "skip-occupied", "clear")

"""gridmap: occupancy grid maps from sonar logs.

The data flow is the architecture: a recording becomes a readings table
(:mod:`gridmap.readings`), the engine (:mod:`gridmap.engine`) folds it into
layers with a sensor model (:mod:`gridmap.models`), and the writers
(:mod:`gridmap.io`) turn layers into PGM, map YAML and PNG files.
"""

__version__ = "0.1.0"

"""`gridmap import`: other logs into our recording layout.

Bags and foreign MCAP files go through the same readers as `gridmap compute`;
CARMEN logs and plain-text tables have parsers of their own here.
"""

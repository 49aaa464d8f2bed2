"""Bags: rosbag2/MCAP reading and writing (:mod:`.bag`), the columnar table of a bag
(:mod:`.table`), the nodes' run stats (:mod:`.runstats`), bags of offline runs
(:mod:`.simbag`) and the disk checks of a recording (:mod:`.storage`).
"""

"""The bag tools (the rosbag2 role): the MCAP reader and writer, record, play, flood."""

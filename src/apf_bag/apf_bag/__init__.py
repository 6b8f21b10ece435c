"""rosbag2-compatible MCAP bags for any topics: recorder, writer, reader, recovery, replay."""

# Everything the detector saw in one camera frame.
# header.stamp is the image's capture time; header.frame_id is normally base_link.
std_msgs/Header header
DetectedObject[] objects

"""Input: candidate and gripper files, read and validated."""

"""Downstream tasks run after exploration (paper Sec. 4.2): ``pointnav`` (pointnav.py, with the
difficult-episode finder in difficult_episodes.py)."""

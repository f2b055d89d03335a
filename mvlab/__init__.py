"""mvlab: simultaneous multi-view object recognition and grasping in open-ended domains."""

__version__ = "0.1.0"

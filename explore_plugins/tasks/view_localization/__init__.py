"""view localization: retrieval network R, pose predictor P, localizer, trainer and task."""

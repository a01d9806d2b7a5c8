"""Controllers: the PI law and the feedback estimators it closes the loop on."""

from .feedback import FeedbackController, FeedbackEstimator, HeldMeasurement
from .pi import PILaw

__all__ = ["PILaw", "FeedbackController", "FeedbackEstimator", "HeldMeasurement"]

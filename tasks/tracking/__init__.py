"""The keypoint-tracking family (BeyondMimic's recipe, ``recipe.py``) and its task,
Track-Stand-Squat."""

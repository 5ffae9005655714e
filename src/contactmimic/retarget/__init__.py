"""Retargeting tools: contact-label extraction from retargeted trajectories (``labels``)."""

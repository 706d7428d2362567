"""Tracking: the settings by phase, one field's phases (start estimate, hierarchy, joint
passes, checks), the airborne phase under gravity, and the checkpointed run."""

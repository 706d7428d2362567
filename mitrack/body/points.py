"""The body's named points: joint centres (segment origins) and segment end points.

Landmark files name points their own way; a name map (:mod:`mitrack.body.landmark_names`)
turns them into these names, and inverse kinematics (:mod:`mitrack.body.ik`) fits the pose
variables to them. A joint centre is the origin of the segment it moves, as the body file
defines it (:class:`mitrack.body.model.Segment`).
"""

from __future__ import annotations

__all__ = ["JOINT_CENTRES", "END_POINTS"]

#: Joint centre name -> segment whose origin it is.
JOINT_CENTRES = {
    "pelvis": "pelvis",
    "lumbar": "abdomen",
    "thoracic": "thorax",
    "neck": "head",
    "l_sternoclavicular": "l_clavicle",
    "r_sternoclavicular": "r_clavicle",
    "l_shoulder": "l_upper_arm",
    "r_shoulder": "r_upper_arm",
    "l_elbow": "l_forearm",
    "r_elbow": "r_forearm",
    "l_wrist": "l_hand",
    "r_wrist": "r_hand",
    "l_hip": "l_thigh",
    "r_hip": "r_thigh",
    "l_knee": "l_calf",
    "r_knee": "r_calf",
    "l_ankle": "l_foot",
    "r_ankle": "r_foot",
}

#: Segment end points (defined from the body's geometry by :mod:`mitrack.body.ik`).
END_POINTS = ("head_top", "l_hand_end", "r_hand_end", "l_heel", "r_heel", "l_toe", "r_toe")

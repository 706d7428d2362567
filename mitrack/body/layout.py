"""The layout of a derived body: its 18 segments, their pose variables and default colours.

Data for :mod:`mitrack.body.derive`, which turns a Yeadon (1990) measurement file into body
files. Frames: x forward, y left, z up (the parent segment's frame at the zero pose); angles
and bounds in degrees, translations in metres.
"""

# Linear sRGB reflectances of the default clothing (leotard, skin, hair, tights, socks).
LEOTARD = [0.06, 0.14, 0.50]
SKIN = [0.62, 0.40, 0.30]
HAIR = [0.10, 0.06, 0.03]
TIGHTS = [0.55, 0.55, 0.60]
SOCKS = [0.85, 0.85, 0.85]

# Long semi-axis of a volume-matched limb ellipsoid over its stretch's half-length, so that
# neighbours meet.
OVERLAP_LIMB = 1.3


# name, parent, group of the 18 segments (parents first)
SEGMENTS = [
    ("pelvis", "", "pelvis"),
    ("abdomen", "pelvis", "trunk"),
    ("thorax", "abdomen", "trunk"),
    ("head", "thorax", "head"),
    ("l_clavicle", "thorax", "arms"),
    ("r_clavicle", "thorax", "arms"),
    ("l_upper_arm", "l_clavicle", "arms"),
    ("r_upper_arm", "r_clavicle", "arms"),
    ("l_forearm", "l_upper_arm", "arms"),
    ("r_forearm", "r_upper_arm", "arms"),
    ("l_hand", "l_forearm", "arms"),
    ("r_hand", "r_forearm", "arms"),
    ("l_thigh", "pelvis", "legs"),
    ("r_thigh", "pelvis", "legs"),
    ("l_calf", "l_thigh", "legs"),
    ("r_calf", "r_thigh", "legs"),
    ("l_foot", "l_calf", "legs"),
    ("r_foot", "r_calf", "legs"),
]

# Joint-angle names, left-side axes (parent frame: x forward, y left, z up), bounds (deg)
# and meaning. Right-side axes are the mirror image (-x, y, -z) so that positive values mean
# the same movement on both sides.
JOINTS = {
    "abdomen": [
        ("abdomen_flexion", [0, 1, 0], (-60, 90), "trunk bends forward (+)"),
        ("abdomen_lateral_flexion", [-1, 0, 0], (-45, 45), "trunk bends to the left (+)"),
        ("abdomen_torsion", [0, 0, 1], (-60, 60), "upper trunk turns to the left (+)"),
    ],
    "thorax": [
        ("thorax_flexion", [0, 1, 0], (-60, 90), "chest bends forward (+)"),
        ("thorax_lateral_flexion", [-1, 0, 0], (-45, 45), "chest bends to the left (+)"),
        ("thorax_torsion", [0, 0, 1], (-60, 60), "chest turns to the left (+)"),
    ],
    "head": [
        ("head_flexion", [0, 1, 0], (-70, 80), "head nods forward (+)"),
        ("head_lateral_flexion", [-1, 0, 0], (-50, 50), "head tilts to the left (+)"),
        ("head_torsion", [0, 0, 1], (-80, 80), "head turns to the left (+)"),
    ],
    "clavicle": [
        ("clavicle_elevation", [1, 0, 0], (-15, 45), "shoulder rises (+)"),
        ("clavicle_protraction", [0, 0, -1], (-30, 30), "shoulder moves forward (+)"),
        ("clavicle_rotation", [0, 1, 0], (-30, 45), "clavicle rolls forward about its length (+)"),
    ],
    "upper_arm": [
        ("arm_elevation", [0, -1, 0], (-90, 200), "arm raised forward (flexion, +)"),
        ("arm_abduction", [1, 0, 0], (-45, 200), "arm raised sideways (+)"),
        ("arm_rotation", [0, 0, -1], (-100, 100), "internal rotation (+)"),
    ],
    "forearm": [
        ("forearm_elevation", [0, -1, 0], (-10, 160), "elbow flexion (+)"),
        ("forearm_abduction", [1, 0, 0], (-30, 30), "forearm deviates outward (+)"),
        ("forearm_rotation", [0, 0, -1], (-90, 90), "pronation (+)"),
    ],
    "hand": [
        ("hand_elevation", [0, -1, 0], (-80, 80), "wrist flexion, palm forward (+)"),
        ("hand_abduction", [1, 0, 0], (-30, 40), "hand deviates outward (+)"),
        ("hand_rotation", [0, 0, -1], (-20, 20), "hand turns inward (+)"),
    ],
    "thigh": [
        ("thigh_elevation", [0, -1, 0], (-40, 160), "hip flexion, thigh forward (+)"),
        ("thigh_abduction", [1, 0, 0], (-45, 90), "thigh sideways outward (+)"),
        ("thigh_rotation", [0, 0, -1], (-60, 60), "internal rotation (+)"),
    ],
    "calf": [
        ("calf_elevation", [0, 1, 0], (-10, 160), "knee flexion, calf backward (+)"),
        ("calf_abduction", [1, 0, 0], (-15, 15), "calf outward (+)"),
        ("calf_rotation", [0, 0, -1], (-40, 40), "internal rotation (+)"),
    ],
    "foot": [
        ("foot_elevation", [0, -1, 0], (-20, 120), "dorsiflexion from pointed toes (+; 90 = standing)"),
        ("foot_abduction", [1, 0, 0], (-40, 40), "eversion (+)"),
        ("foot_rotation", [0, 0, -1], (-40, 40), "toes turn inward (+)"),
    ],
}

ROOT_VARIABLES = [
    ("pelvis_ap", "translation", [1, 0, 0], (-50, 50), "pelvis origin, anterior-posterior lab axis X (m)"),
    ("pelvis_lateral", "translation", [0, 1, 0], (-50, 50), "pelvis origin, lateral lab axis Y, left + (m)"),
    ("pelvis_vertical", "translation", [0, 0, 1], (-50, 50), "pelvis origin, vertical lab axis Z (m)"),
    ("somersault", "orientation", [0, 1, 0], (-1080, 1080), "about the body's lateral axis; forward +"),
    ("tilt", "orientation", [1, 0, 0], (-90, 90),
     "about the body's anterior axis after somersault; head to the right +"),
    ("twist", "orientation", [0, 0, 1], (-1080, 1080), "about the longitudinal axis after tilt; to the left +"),
]  # fmt: skip
